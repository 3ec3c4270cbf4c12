"""Which markers share a wall: vertical planes fitted to a marker map.

Markers stuck on one flat vertical wall have one normal and lie in one
plane.  From a first optimised map, :func:`fit_walls` groups markers whose
(horizontal) normals agree within ``angle_deg`` and whose centres lie within
``max_offset`` of a common plane, largest group first; each group's plane
is then fitted to the centres (a line through them in the horizontal plane,
so the wall's direction comes from the *positions* — metres of baseline —
rather than from the single markers' poorly observed tilts).  The planes go
back into the bundle adjustment as priors (:class:`.bundle.BundleConfig`).
"""

from __future__ import annotations

import numpy as np

from .markermap import MarkerMap


def fit_walls(
    mm: MarkerMap,
    up: np.ndarray | None = None,
    *,
    angle_deg: float = 20.0,
    max_offset: float = 0.05,
    min_markers: int = 3,
) -> tuple:
    """Vertical wall planes of a marker map.

    Parameters
    ----------
    mm : MarkerMap
    up : (3,) — the vertical in the map frame (default: the root marker's y axis)
    angle_deg : float — normals within this angle start a wall together; the fitted plane then
        takes every marker within ``max_offset`` of it that faces its side
    max_offset : float, metres — distance from the wall plane a member may have
    min_markers : int — smaller groups get no plane

    Returns
    -------
    tuple of (normal (3,), offset float, ids tuple): ``normal · p = offset`` for the
    members' centres ``p``, ``normal`` horizontal and facing like the markers.
    """
    up = np.array([0.0, 1.0, 0.0]) if up is None else np.asarray(up, float) / np.linalg.norm(up)
    n = mm.T[:, :3, 2] - np.outer(mm.T[:, :3, 2] @ up, up)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    c = mm.centres
    free = np.ones(len(mm), bool)
    cos = np.cos(np.radians(angle_deg))
    planes = []
    while free.sum() >= min_markers:
        best = None
        for i in np.flatnonzero(free):
            g = free & (n @ n[i] > cos) & (np.abs((c - c[i]) @ n[i]) < max_offset)
            if best is None or g.sum() > best.sum():
                best = g
        if best.sum() < min_markers:
            break
        for _ in range(2):  # fit, then take the markers in the fitted plane that face its side
            # (a marker whose orientation is still far off, e.g. 50° after a poor start, joins
            # by its position and the wall prior turns it; one on the perpendicular wall near a
            # corner, 90° off, does not)
            normal, offset = _fit_plane(c[best], n[best], up)
            facing = n @ normal > np.cos(np.radians(65.0))
            best = best | (free & facing & (np.abs(c @ normal - offset) < max_offset))
        normal, offset = _fit_plane(c[best], n[best], up)
        planes.append((tuple(normal.tolist()), float(offset), tuple(int(i) for i in mm.ids[best])))
        free &= ~best
    return tuple(planes)


def _fit_plane(c: np.ndarray, n: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, float]:
    mean_n = n.mean(0)
    mean_n /= np.linalg.norm(mean_n)
    ch = c - np.outer(c @ up, up)  # centres projected onto the horizontal plane
    d = ch - ch.mean(0)
    if len(c) >= 2 and np.linalg.norm(d, axis=1).max() > 0.2:
        _, _, vt = np.linalg.svd(d)
        along = vt[0] - (vt[0] @ up) * up
        normal = np.cross(up, along / np.linalg.norm(along))
        normal *= np.sign(normal @ mean_n) or 1.0
    else:
        normal = mean_n
    return normal, float(np.mean(c @ normal))
