"""Hokuyo URG-04LX laser scans by ray casting against the world's segments.

The beam layout defaults to the real URG in
``../shared/data/rosbag1/laser_scan_matcher_demo.bag``: 681 beams from
-2.0862 to +2.0862 rad (0.00614 rad apart), 0.02–5.6 m, 10 scans per second,
``time_increment`` = 0.1 s / 1024 (the mirror's step), ranges in whole
millimetres.

Error model (URG-04LX datasheet: ±10 mm from 0.06 to 1 m, 1 % of the range
beyond):

- Gaussian range noise with std ``noise_abs`` below 1 m and
  ``noise_rel × range`` beyond, then quantised to 1 mm;
- no return beyond ``range_max`` (nothing there), with growing probability
  from 4 m to ``range_max`` (weak echo), at grazing incidence (beyond
  ``grazing_dropout_deg``), and rarely at random;
- mixed pixels: at a depth edge the beam's footprint straddles two surfaces
  and, with probability ``mixed_pixel_prob``, the URG reports a range
  somewhere between them (the "veiling" points every URG user filters);
- motion during the sweep: each beam is cast from the laser pose at its own
  time ``stamp + i × time_increment`` (the robot moves while the mirror turns);
- only walls/obstacles taller than the scan plane are seen.

A missing return is written as ``+inf`` by default (REP 117; ``no_return``
``"nan"`` or ``"zero"`` on request; the 2010 ROS 1 bag's driver wrote 0.0).
:meth:`lego_slam.io.types.ScanStream.valid` masks all of them.
"""

from __future__ import annotations

import numpy as np

from ..core.geometry import compose
from .geometry2d import ray_segment_intersections
from .params import LidarParams
from .robot import DriveLog

#: seconds between two beams of a URG-04LX (1024 steps per mirror turn, 10 turns per second)
URG_TIME_INCREMENT = 0.1 / 1024


def laser_height(lidar: LidarParams, base_height: float) -> float:
    """Height of the scan plane above the floor, metres."""
    return float(base_height + lidar.mount[2])


def cast_scan(
    laser_poses: np.ndarray, lidar: LidarParams, segments: np.ndarray, rng: np.random.Generator | None
) -> np.ndarray:
    """One scan: ranges ``(B,)`` float32 from per-beam laser poses ``(B, 3)`` (or one ``(3,)``) in ``map``.

    Parameters
    ----------
    laser_poses : (B, 3) or (3,) float
        ``[x, y, yaw]`` of the ``laser`` frame in ``map`` when each beam fires.
    lidar : LidarParams
    segments : (M, 4) float
        Visible edges ``[x0, y0, x1, y1]`` in ``map`` (see ``World.segments``).
    rng : numpy.random.Generator or None
        Noise and dropouts; ``None`` gives the exact ranges (no noise, no
        dropouts, no quantisation), ``inf`` where nothing is within reach.

    Returns
    -------
    ranges : (B,) float32
        Metres; missing returns as configured by ``lidar.no_return``.
    """
    angles = lidar.angles
    poses = np.broadcast_to(np.asarray(laser_poses, dtype=float), (len(angles), 3))
    heading = poses[:, 2] + angles
    u = np.column_stack([np.cos(heading), np.sin(heading)])
    dist, idx = ray_segment_intersections(poses[:, :2], u, segments)
    if rng is None:
        return np.where(dist <= lidar.range_max, dist, np.inf).astype(np.float32)
    hit = np.isfinite(dist)
    # incidence angle between the beam and the surface normal
    seg = segments[np.maximum(idx, 0)]
    e = seg[:, 2:] - seg[:, :2]
    e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
    cos_inc = np.abs(u[:, 0] * e[:, 1] - u[:, 1] * e[:, 0])  # |cross(u, e)| = |cos(angle to normal)|
    incidence = np.degrees(np.arccos(np.clip(cos_inc, 0.0, 1.0)))
    sigma = np.where(dist < 1.0, lidar.noise_abs, lidar.noise_rel * np.where(hit, dist, 0.0))
    r = dist + rng.normal(0.0, 1.0, len(dist)) * sigma
    r = _mixed_pixels(r, dist, lidar, rng)
    r = np.round(r * 1000.0) / 1000.0  # the URG reports whole millimetres
    p_drop = np.full(len(dist), lidar.random_dropout)
    g0 = lidar.grazing_dropout_deg
    p_drop = np.maximum(p_drop, np.clip((incidence - g0) / max(89.0 - g0, 1e-6), 0.0, 1.0))
    far0 = min(4.0, lidar.range_max)
    p_drop = np.maximum(
        p_drop,
        lidar.long_range_dropout * np.clip((dist - far0) / max(lidar.range_max - far0, 1e-6), 0.0, 1.0),
    )
    drop = rng.uniform(size=len(dist)) < p_drop
    missing = ~hit | drop | (r > lidar.range_max) | (dist > lidar.range_max)
    r = np.maximum(r, lidar.range_min)
    fill = {"inf": np.inf, "nan": np.nan, "zero": 0.0}[lidar.no_return]
    return np.where(missing, fill, r).astype(np.float32)


def _mixed_pixels(
    r: np.ndarray, dist: np.ndarray, lidar: LidarParams, rng: np.random.Generator
) -> np.ndarray:
    """Replace some ranges at depth edges by a blend of the two surfaces' ranges."""
    if lidar.mixed_pixel_prob <= 0 or len(dist) < 2:
        return r
    d = np.where(np.isfinite(dist), dist, lidar.range_max + 1.0)
    other = np.concatenate([[d[0]], d[:-1]])  # left neighbour
    right = np.concatenate([d[1:], [d[-1]]])
    use_right = np.abs(right - d) > np.abs(other - d)
    other = np.where(use_right, right, other)
    edge = (np.abs(other - d) > lidar.mixed_pixel_jump) & np.isfinite(dist) & (other <= lidar.range_max)
    mixed = edge & (rng.uniform(size=len(d)) < lidar.mixed_pixel_prob)
    w = rng.uniform(0.1, 0.9, size=len(d))
    return np.where(mixed, w * d + (1.0 - w) * other, r)


def beam_times(stamp: float, lidar: LidarParams) -> np.ndarray:
    """``(B,)`` firing time of every beam of the scan stamped ``stamp`` (first beam), seconds."""
    return stamp + URG_TIME_INCREMENT * np.arange(lidar.n_beams)


def simulate_scans(
    log: DriveLog,
    stamps: np.ndarray,
    lidar: LidarParams,
    segments: np.ndarray,
    rng: np.random.Generator,
    *,
    t_offset: float = 0.0,
) -> np.ndarray:
    """Scans ``(N, B)`` float32 at header ``stamps`` along the true motion ``log``.

    Parameters
    ----------
    log : DriveLog
        True motion of ``base_link`` in ``map`` (times from 0).
    stamps : (N,) float
        Header stamps (time of the first beam), seconds on the bag clock.
    lidar : LidarParams
    segments : (M, 4) float
        Edges taller than the scan plane.
    rng : numpy.random.Generator
    t_offset : float
        Bag-clock time of ``log.t == 0``.
    """
    mount = np.array([lidar.mount[0], lidar.mount[1], lidar.mount[5]])
    out = np.empty((len(stamps), lidar.n_beams), dtype=np.float32)
    for k, s in enumerate(stamps):
        base = log.pose_at(beam_times(float(s), lidar) - t_offset)
        out[k] = cast_scan(compose(base, mount), lidar, segments, rng)
    return out
