"""Poses + scans → map: the mapper, and the report's two first attempts for teaching.

:func:`build_map`
    the mapper: every scan is ray-traced (Bresenham) into one log-odds grid
    that accumulates over time (``strategy="accumulate"``).  With
    ``strategy="rebuild"`` the grid is cleared before each scan — the report's
    first version, in which free space "vanished": only the last scan survives.
:func:`threshold_map`
    the other first attempt: cells with a beam end are occupied and every
    other cell closer to the laser than its maximum range is called free
    ("threshold the depth") — free space then leaks behind walls.
:func:`laser_poses`
    robot trajectory (odometry, ICP, ground truth) + the base_link → laser
    mount → laser poses at the scan times.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.errors import MapError
from ..core.geometry import compose, inverse, se2_from_transform, wrap_angle
from ..core.trajectory import Trajectory
from ..io.types import ScanStream
from .grid import FREE, OCCUPIED, UNKNOWN, GridSpec, LogOddsGrid, SensorModel


@dataclass(frozen=True)
class MappingConfig:
    """Settings of :func:`build_map`.

    Attributes
    ----------
    spec : GridSpec, optional
        The grid's geometry.  Default: the report's 20 × 20 m at 5 cm centred on the origin.
    model : SensorModel, optional
        The beam model (default :class:`SensorModel`, the URG preset).
    strategy : {"accumulate", "rebuild"}
        ``"rebuild"`` clears the grid before every scan (the vanishing free space).
    auto_grow : bool
        Grow the grid when a scan reaches outside it; otherwise such scans are
        skipped (``"laser outside the grid"``).
    history_every : int
        Keep a snapshot every so many integrated scans (0: none).
    """

    spec: GridSpec | None = None
    model: SensorModel | None = None
    strategy: str = "accumulate"
    auto_grow: bool = False
    history_every: int = 0


@dataclass
class MapResult:
    """What :func:`build_map` produced.

    Attributes
    ----------
    grid : LogOddsGrid
        The accumulated grid (its ``spec`` may have grown).
    integrated : (N,) bool
        Which scans went into the map.
    skipped : dict of str to int
        Why the others did not (``"no pose"``, ``"no usable beam"``, ...).
    history : list of (stamp, (H, W) int8)
        Snapshots of the −1/0/100 map every ``MappingConfig.history_every`` scans (empty if 0).
    """

    grid: LogOddsGrid
    integrated: np.ndarray
    skipped: dict[str, int] = field(default_factory=dict)
    history: list[tuple[float, np.ndarray]] = field(default_factory=list)

    @property
    def occupancy(self) -> np.ndarray:
        """(H, W) int8: the final map, −1 / 0 / 100."""
        return self.grid.to_occupancy()


def laser_poses(
    trajectory,
    stamps: np.ndarray,
    T_base_laser: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Laser poses at ``stamps`` from a robot trajectory.

    Parameters
    ----------
    trajectory : lego_slam.core.trajectory.Trajectory
        Poses of ``base_link`` in the map (or odom) frame.
    stamps : (N,) float
        Scan times, seconds.
    T_base_laser : (4, 4) or None
        Mount of the laser in ``base_link`` (e.g. ``rec.tf.lookup("base_link",
        "laser")``); None: the laser sits at ``base_link``.

    Returns
    -------
    poses : (N, 3) float
        ``[x, y, yaw]`` of the laser; NaN rows where ``stamps`` fall outside the trajectory.
    ok : (N,) bool
        Rows that are valid.
    """
    stamps = np.asarray(stamps, dtype=float).reshape(-1)
    poses = np.full((stamps.size, 3), np.nan)
    t = np.asarray(trajectory.stamps, dtype=float)
    ok = (stamps >= t[0]) & (stamps <= t[-1]) if t.size else np.zeros(stamps.size, bool)
    if ok.any():
        base = trajectory.interpolate(stamps[ok]).se2
        mount = np.zeros(3) if T_base_laser is None else se2_from_transform(np.asarray(T_base_laser))
        poses[ok] = compose(base, np.broadcast_to(mount, base.shape))
    ok &= np.isfinite(poses).all(axis=1)
    return poses, ok


def anchor_start(trajectory, reference, name: str | None = None):
    """Express ``trajectory`` (e.g. odometry in ``odom``) in the frame of ``reference`` (e.g. ``map``).

    The two are made to agree at the first time both cover: ``T_ref_traj =
    ref(t0) ∘ traj(t0)⁻¹``.  This is what a robot knows when it starts from a
    known pose; it is *not* a best-fit alignment, so drift stays visible.

    Parameters
    ----------
    trajectory, reference : lego_slam.core.trajectory.Trajectory

    Returns
    -------
    Trajectory
        Same stamps, poses in ``reference.frame_id``.
    """
    t0 = max(float(trajectory.stamps[0]), float(reference.stamps[0]))
    if t0 > min(float(trajectory.stamps[-1]), float(reference.stamps[-1])):
        raise MapError("anchor_start: the trajectories do not overlap in time")
    a = trajectory.interpolate(np.array([t0])).se2[0]
    b = reference.interpolate(np.array([t0])).se2[0]
    T = compose(b, inverse(a))
    se = trajectory.se2
    return Trajectory.from_se2(
        trajectory.stamps,
        compose(np.broadcast_to(T, se.shape), se),
        frame_id=reference.frame_id,
        child_frame_id=trajectory.child_frame_id,
        name=name or trajectory.name,
    )


def beam_poses(start: np.ndarray, end: np.ndarray, n_beams: int) -> np.ndarray:
    """Per-beam laser poses (B, 3), moving at constant velocity from ``start`` (first beam) to ``end`` (last)."""
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    delta = end - start
    delta[2] = wrap_angle(delta[2])
    f = np.linspace(0.0, 1.0, n_beams)[:, None]
    out = start + f * delta
    out[:, 2] = wrap_angle(out[:, 2])
    return out


def scan_poses(
    trajectory,
    scans: ScanStream,
    T_base_laser: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Laser poses at the first and the last beam of every scan (for :func:`build_map`).

    The last beam fires ``(B - 1) * time_increment`` after the first (the scan's
    stamp); with ``time_increment == 0`` only the start poses are returned
    (``end`` is None).  Rows outside the trajectory are NaN.
    """
    start, _ = laser_poses(trajectory, scans.stamps, T_base_laser)
    sweep = scans.time_increment * max(scans.n_beams - 1, 0)
    if not sweep > 0:
        return start, None
    end, _ = laser_poses(trajectory, scans.stamps + sweep, T_base_laser)
    return start, end


def build_map(
    scans: ScanStream,
    poses: np.ndarray,
    *,
    poses_end: np.ndarray | None = None,
    config: MappingConfig | None = None,
    indices: np.ndarray | None = None,
    progress: bool = False,
) -> MapResult:
    """Build an occupancy grid from scans taken at known laser poses.

    Parameters
    ----------
    scans : ScanStream
        ``N`` scans (ranges in metres, angles in the laser frame).
    poses : (N, 3) float
        Laser pose ``[x, y, yaw]`` of each scan in the map frame; rows with
        NaN are skipped (counted under ``"no pose"``).
    poses_end : (N, 3) float, optional
        Laser pose at the *last* beam of each scan (see :func:`scan_poses`): the
        beams in between are de-skewed at constant velocity (rows with NaN fall
        back to the start pose).  A robot turning at
        0.8 rad/s during the URG's 67 ms sweep would otherwise smear a wall 3 m
        away by 15 cm.
    config : MappingConfig, optional
        Grid, sensor model, strategy, growth and snapshots (default :class:`MappingConfig`).
    indices : (K,) int, optional
        Integrate only these scans (in this order).
    progress : bool
        Show a ``tqdm`` progress bar.
    """
    cfg = config or MappingConfig()
    if cfg.strategy not in ("accumulate", "rebuild"):
        raise MapError(f"unknown mapping strategy {cfg.strategy!r} (use 'accumulate' or 'rebuild')")
    poses = np.asarray(poses, dtype=float)
    if poses.shape != (len(scans), 3):
        raise MapError(f"need one laser pose [x, y, yaw] per scan: {len(scans)} scans, poses {poses.shape}")
    if poses_end is not None:
        poses_end = np.asarray(poses_end, dtype=float)
        if poses_end.shape != poses.shape:
            raise MapError(f"poses_end {poses_end.shape} must match poses {poses.shape}")
    grid = LogOddsGrid(cfg.spec or GridSpec(), cfg.model or SensorModel(), auto_grow=cfg.auto_grow)
    order = np.arange(len(scans)) if indices is None else np.asarray(indices, dtype=int).reshape(-1)
    integrated = np.zeros(len(scans), dtype=bool)
    skipped: dict[str, int] = {}
    history: list[tuple[float, np.ndarray]] = []
    n_done = 0
    iterator = order
    if progress:
        from tqdm.auto import tqdm  # tqdm: slow to import, progress bars only

        iterator = tqdm(order, desc="mapping", unit="scan")
    for i in iterator:
        pose = poses[i]
        if poses_end is not None and np.isfinite(poses_end[i]).all():
            pose = beam_poses(poses[i], poses_end[i], scans.n_beams)
        if not np.isfinite(pose).all():
            skipped["no pose"] = skipped.get("no pose", 0) + 1
            continue
        try:
            rays = grid.rays(scans.ranges[i], scans.angles, pose, scans.range_min, scans.range_max)
        except MapError as exc:
            reason = "no usable beam" if "no usable beam" in str(exc) else "laser outside the grid"
            skipped[reason] = skipped.get(reason, 0) + 1
            continue
        if cfg.strategy == "rebuild":
            grid.reset()
        grid.apply(rays)
        integrated[i] = True
        n_done += 1
        if cfg.history_every and n_done % cfg.history_every == 0:
            history.append((float(scans.stamps[i]), grid.to_occupancy()))
    return MapResult(grid, integrated, skipped, history)


def threshold_map(
    scans: ScanStream,
    poses: np.ndarray,
    *,
    spec: GridSpec | None = None,
    radius: float | None = None,
    min_hits: int = 1,
) -> np.ndarray:
    """The "threshold the depth" map (for teaching; not a good mapper).

    A cell is occupied when at least ``min_hits`` beam ends fall in it; every
    other cell within ``radius`` (default: the scan's ``range_max``) of some
    laser position is called free, whether a beam saw it or not.

    Returns
    -------
    (H, W) int8
        −1 / 0 / 100.
    """
    spec = spec or GridSpec()
    poses = np.asarray(poses, dtype=float)
    radius = float(scans.range_max if radius is None else radius)
    hits = np.zeros(spec.height * spec.width, dtype=np.int64)
    near = np.zeros(spec.shape, dtype=bool)
    valid = scans.valid()
    centres = spec.cell_to_world(np.stack(np.meshgrid(np.arange(spec.width), np.arange(spec.height)), -1))
    for i in range(len(scans)):
        p = poses[i]
        if not np.isfinite(p).all():
            continue
        r = scans.ranges[i][valid[i]].astype(float)
        th = p[2] + scans.angles[valid[i]]
        cells = spec.world_to_cell(p[:2] + r[:, None] * np.c_[np.cos(th), np.sin(th)])
        inside = spec.inside(cells)
        np.add.at(hits, cells[inside, 1] * spec.width + cells[inside, 0], 1)
        c0, r0 = spec.world_to_cell(p[:2] - radius)
        c1, r1 = spec.world_to_cell(p[:2] + radius) + 1
        c0, r0, c1, r1 = max(c0, 0), max(r0, 0), min(c1, spec.width), min(r1, spec.height)
        if c0 < c1 and r0 < r1:
            win = centres[r0:r1, c0:c1]
            near[r0:r1, c0:c1] |= np.hypot(win[..., 0] - p[0], win[..., 1] - p[1]) <= radius
    occ = np.full(spec.shape, UNKNOWN, dtype=np.int8)
    occ[near] = FREE
    occ[hits.reshape(spec.shape) >= min_hits] = OCCUPIED
    return occ
