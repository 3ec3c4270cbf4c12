"""Scan-like synthetic test data for ICP: a small room ray-cast from a robot pose.

The report's day-2 test moves a point set by a known transform and asks ICP
to find it again.  A random cloud is a poor stand-in for lidar data, so this
module casts beams in an asymmetric room (walls, a pillar, a box) and
returns what a planar laser would see: ordered points on line segments, with
occlusion, optional range noise and a range limit.

Examples
--------
>>> pts = room_scan([0.0, 0.0, 0.0], n_beams=360)
>>> pts.shape[1], 300 < len(pts) <= 360
(2, True)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..core import geometry as geo

__all__ = [
    "ROOM_SEGMENTS",
    "CORRIDOR_SEGMENTS",
    "cast_rays",
    "room_scan",
    "corridor_scan",
    "scan_ranges",
]


def _polyline(points: list[tuple[float, float]], closed: bool = True) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    q = np.roll(p, -1, axis=0) if closed else p[1:]
    p = p if closed else p[:-1]
    return np.column_stack([p, q])


#: Room walls and obstacles as segments ``(M, 4)`` ``[x0, y0, x1, y1]``, metres.
ROOM_SEGMENTS = np.vstack(
    [
        _polyline([(-3.0, -2.0), (4.0, -2.0), (4.0, 1.0), (2.5, 1.0), (2.5, 3.0), (-3.0, 3.0)]),
        _polyline([(1.0, 0.5), (1.6, 0.5), (1.6, 1.1), (1.0, 1.1)]),  # box
        _polyline([(-1.8, -0.8), (-1.5, -1.1), (-1.2, -0.8), (-1.5, -0.5)]),  # pillar
    ]
)

#: A long featureless corridor, 2 m wide, 40 m long.
CORRIDOR_SEGMENTS = np.array([[-20.0, -1.0, 20.0, -1.0], [-20.0, 1.0, 20.0, 1.0]])


def cast_rays(segments: ArrayLike, origin: ArrayLike, directions: ArrayLike) -> np.ndarray:
    """Distance along each unit ray ``(B, 2)`` from ``origin (2,)`` to the first segment hit (inf: none)."""
    seg = np.asarray(segments, dtype=float).reshape(-1, 4)
    o = np.asarray(origin, dtype=float).reshape(2)
    d = np.asarray(directions, dtype=float).reshape(-1, 2)
    a = seg[:, :2] - o  # (M, 2)
    e = seg[:, 2:] - seg[:, :2]  # (M, 2)
    # solve o + s d = a0 + u e  →  s d − u e = a
    den = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])  # (B, M)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (a[None, :, 0] * (-e[None, :, 1]) - a[None, :, 1] * (-e[None, :, 0])) / den
        u = (d[:, None, 0] * a[None, :, 1] - d[:, None, 1] * a[None, :, 0]) / den
    hit = (np.abs(den) > 1e-12) & (s > 1e-9) & (u >= 0) & (u <= 1)
    return np.where(hit, s, np.inf).min(axis=1)


def scan_ranges(
    segments: ArrayLike,
    pose: ArrayLike,
    angles: ArrayLike,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Ranges ``(B,)`` of the beams ``angles`` (laser frame) of a laser at ``pose`` among ``segments``.

    ``inf`` where a beam hits nothing; ``noise`` (metres, needs ``rng``) adds
    Gaussian range noise to the hits.
    """
    pose = np.asarray(pose, dtype=float).reshape(3)
    a = np.asarray(angles, dtype=float).reshape(-1) + pose[2]
    r = cast_rays(segments, pose[:2], np.column_stack([np.cos(a), np.sin(a)]))
    if noise > 0:
        if rng is None:
            raise ValueError("range noise needs a numpy Generator (rng)")
        r = r + rng.normal(0.0, noise, size=r.shape)
    return r


def beam_angles(n_beams: int, fov: float = 2 * np.pi) -> np.ndarray:
    """``(n_beams,)`` beam angles spread evenly over ``fov`` radians, centred on the laser's +x axis."""
    return np.linspace(-fov / 2, fov / 2, n_beams, endpoint=fov < 2 * np.pi - 1e-9)


def _scan(
    segments: np.ndarray,
    pose: ArrayLike,
    angles: ArrayLike,
    range_max: float,
    noise: float,
    rng: np.random.Generator | None,
) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    angles = np.asarray(angles, dtype=float).reshape(-1)
    world_dirs = np.column_stack([np.cos(angles + pose[2]), np.sin(angles + pose[2])])
    r = cast_rays(segments, pose[:2], world_dirs)
    if noise > 0:
        if rng is None:
            raise ValueError("range noise needs a numpy Generator (rng)")
        r = r + rng.normal(0.0, noise, size=r.shape)
    keep = np.isfinite(r) & (r <= range_max)
    return np.column_stack([r[keep] * np.cos(angles[keep]), r[keep] * np.sin(angles[keep])])


def room_scan(
    pose: ArrayLike = (0.0, 0.0, 0.0),
    *,
    n_beams: int = 360,
    range_max: float = 10.0,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    angles: ArrayLike | None = None,
) -> np.ndarray:
    """Points ``(M, 2)`` in the laser frame of a scan taken at ``pose`` ``[x, y, yaw]`` in :data:`ROOM_SEGMENTS`.

    Parameters
    ----------
    pose : (3,) float
        Laser pose in the room (metres, radians).
    n_beams : int
        Beams spread evenly over the full circle (:func:`beam_angles`).
    range_max : float
        Longer returns are dropped, metres.
    noise : float
        Standard deviation of Gaussian range noise, metres (needs ``rng``).
    angles : (B,) float, optional
        Explicit beam angles (radians, laser frame) instead of ``n_beams``; e.g.
        ``beam_angles(240, np.radians(240))`` for a 240° scanner.
    """
    return _scan(
        ROOM_SEGMENTS, pose, beam_angles(n_beams) if angles is None else angles, range_max, noise, rng
    )


def corridor_scan(
    pose: ArrayLike = (0.0, 0.0, 0.0),
    *,
    n_beams: int = 360,
    range_max: float = 8.0,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    angles: ArrayLike | None = None,
) -> np.ndarray:
    """Like :func:`room_scan` in the featureless :data:`CORRIDOR_SEGMENTS` (both ends out of range)."""
    return _scan(
        CORRIDOR_SEGMENTS, pose, beam_angles(n_beams) if angles is None else angles, range_max, noise, rng
    )


def world_points(pose: ArrayLike, points: ArrayLike) -> np.ndarray:
    """Laser-frame points of a scan at ``pose`` expressed in the room frame."""
    return geo.transform_points(pose, points)
