"""Planar geometry the simulator needs: rays against segments, point–segment distance, polygons.

All functions are vectorised over numpy arrays; coordinates are metres in
one common frame (``map``).
"""

from __future__ import annotations

import numpy as np


def ray_segment_intersections(
    origins: np.ndarray, directions: np.ndarray, segments: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance along every ray to the nearest segment, and which segment it hit.

    Parameters
    ----------
    origins : (R, 2) or (2,) float
        Ray start points.
    directions : (R, 2) float
        Unit ray directions.
    segments : (M, 4) float
        ``[x0, y0, x1, y1]`` rows.

    Returns
    -------
    distance : (R,) float
        ``inf`` where the ray hits nothing.
    index : (R,) int
        Index of the segment hit, ``-1`` where nothing is hit.

    Examples
    --------
    >>> d, i = ray_segment_intersections(np.zeros(2), np.array([[1.0, 0.0]]), np.array([[2.0, -1, 2, 1]]))
    >>> float(d[0]), int(i[0])
    (2.0, 0)
    """
    o = np.broadcast_to(np.asarray(origins, dtype=float), np.shape(directions))
    u = np.asarray(directions, dtype=float)
    s = np.asarray(segments, dtype=float).reshape(-1, 4)
    if len(s) == 0:
        return np.full(len(u), np.inf), np.full(len(u), -1)
    a = s[None, :, :2]
    e = s[None, :, 2:] - s[None, :, :2]  # (1, M, 2)
    w = a - o[:, None, :]  # (R, M, 2)
    ux, uy = u[:, None, 0], u[:, None, 1]
    den = ux * e[..., 1] - uy * e[..., 0]  # cross(u, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / den  # distance along the ray
        v = (w[..., 0] * uy - w[..., 1] * ux) / den  # position along the segment
    hit = (np.abs(den) > 1e-12) & (t > 1e-9) & (v >= 0.0) & (v <= 1.0)
    t = np.where(hit, t, np.inf)
    idx = np.argmin(t, axis=1)
    dist = t[np.arange(len(u)), idx]
    return dist, np.where(np.isfinite(dist), idx, -1)


def point_segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """``(N, M)`` distance from every point ``(N, 2)`` to every segment ``(M, 4)``.

    Examples
    --------
    >>> float(point_segment_distance(np.array([[0.0, 1.0]]), np.array([[-1.0, 0, 1, 0]]))[0, 0])
    1.0
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))[:, None, :]
    s = np.asarray(segments, dtype=float).reshape(-1, 4)
    a, b = s[None, :, :2], s[None, :, 2:]
    ab = b - a
    L2 = np.maximum(np.sum(ab * ab, axis=-1), 1e-18)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / L2, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: even–odd rule test of points ``(N, 2)`` against a polygon ``(K, 2)``.

    Examples
    --------
    >>> sq = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    >>> points_in_polygon(np.array([[0.5, 0.5], [2.0, 0.5]]), sq).tolist()
    [True, False]
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    poly = np.asarray(polygon, dtype=float)
    x, y = p[:, 0:1], p[:, 1:2]
    x0, y0 = poly[None, :, 0], poly[None, :, 1]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.sum(crosses & (x < xint), axis=1) % 2 == 1


def segment_blocked(p: np.ndarray, q: np.ndarray, segments: np.ndarray, clearance: float = 0.0) -> bool:
    """Whether the straight path ``p → q`` passes within ``clearance`` of any segment."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    n = max(2, int(np.ceil(np.linalg.norm(q - p) / 0.02)) + 1)
    samples = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
    return bool(point_segment_distance(samples, segments).min() < clearance)
