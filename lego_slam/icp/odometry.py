"""Lidar odometry: chain scan registrations over a whole recording into a trajectory.

Two modes:

* ``scan2scan`` — register every scan Sₙ onto the one before, Sₙ₋₁, and
  compose the increments (the report's pipeline);
* ``scan2map`` — register every scan onto a local map: the points of the last
  few *keyframes* (a new keyframe every ``keyframe_distance`` metres or
  ``keyframe_angle`` radians), voxel-filtered, in the odometry frame.  Errors
  then grow per keyframe rather than per scan, and a robot standing still does
  not drift at all.

The initial guess of every registration is the wheel-odometry increment when
the recording has odometry (``rec.odom()`` for bags, the pose fields of
CARMEN ``FLASER`` lines), else a constant-velocity prediction.  A
registration that fails (too few points or correspondences, degenerate
geometry) falls back to that prediction, and is counted.

The trajectory is the pose of ``base_link`` in the odometry frame, starting
at the first wheel-odometry pose (or the origin), stamped with the scan times.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from .. import geometry as geo
from ..errors import RecordingError, RegistrationError
from ..io.types import OdometryStream, ScanStream
from ..scan import mount_pose, ranges_to_points, to_base, voxel_downsample
from ..trajectory import Trajectory
from .config import ICPConfig
from .core import ICPTarget, icp

__all__ = ["OdometryConfig", "LidarOdometryResult", "lidar_odometry", "odometry_from_recording", "odom_at"]

MODES = ("scan2scan", "scan2map")
PRIORS = ("auto", "odom", "constant_velocity", "none")


@dataclass(frozen=True)
class OdometryConfig:
    """Parameters of :func:`lidar_odometry`.

    Attributes
    ----------
    mode : {"scan2scan", "scan2map"}
    icp : ICPConfig
        Registration parameters.
    prior : {"auto", "odom", "constant_velocity", "none"}
        Initial guess: wheel odometry (``auto`` uses it when present), a
        constant-velocity prediction, or the previous pose.
    max_range : float
        Beams longer than this are dropped as well (metres): long returns are
        sparse, and CARMEN logs mark "no return" with the maximum range.
    stride : int
        Use every ``stride``-th beam of the source scan.
    voxel : float
        Voxel filter of the source scan, metres (0: none).
    keyframe_distance, keyframe_angle : float
        Motion since the last keyframe (metres, radians) that makes a new one.
    submap_keyframes : int
        Most recent keyframes in the local map.
    submap_radius : float
        Also put every older keyframe within this distance (metres) of the
        newest one into the map (0: recent keyframes only).
    map_voxel : float
        Voxel filter of the local map, metres.
    max_correction : float
        A registration that moves the prediction by more than this (metres)
        is rejected in favour of the prediction (``inf``: never).
    prior_sigma : (float, float)
        Standard deviations (metres, radians) of the prediction per scan; when
        positive (point-to-line only; ``(0, 0)`` switches it off), each registration is a MAP estimate with the
        prediction as a Gaussian prior, so directions the scan does not fix
        (a corridor) follow the wheels instead of failing.
    scan_sigma : float
        Point-to-line residual standard deviation (metres) that scales that prior.
    multi_start : bool
        When the wheel-odometry and constant-velocity predictions disagree
        (by 2 cm or 1°), register from both and keep the result with more
        inliers (guards against a wheel prior that lags a fast turn).
    """

    mode: str = "scan2map"
    icp: ICPConfig = field(
        default_factory=lambda: ICPConfig(
            method="p2l",
            correspondence="unique",
            max_distance=0.3,
            max_iterations=30,
            normal_k=15,
            eps_translation=1e-4,
            eps_rotation=1e-4,
            coarse_stride=3,
            fine_iterations=1,
        )
    )
    prior: str = "auto"
    max_range: float = 30.0
    stride: int = 1
    voxel: float = 0.03
    keyframe_distance: float = 0.3
    keyframe_angle: float = 0.2
    submap_keyframes: int = 10
    submap_radius: float = 0.0
    map_voxel: float = 0.04
    max_correction: float = 0.5
    multi_start: bool = False
    prior_sigma: tuple[float, float] = (0.0, 0.0)
    scan_sigma: float = 0.02

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"OdometryConfig.mode must be one of {MODES}, got {self.mode!r}")
        if self.prior not in PRIORS:
            raise ValueError(f"OdometryConfig.prior must be one of {PRIORS}, got {self.prior!r}")
        if self.submap_keyframes < 1:
            raise ValueError("OdometryConfig.submap_keyframes must be >= 1")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def preset(cls, name: str) -> OdometryConfig:
        """Named settings: ``"default"`` (dense URG scans, e.g. the kit's bags) or ``"carmen"``.

        ``"carmen"`` suits 180-beam, 1° SICK logs with a lagging wheel prior
        (ACES): no voxel filter, no coarse stage, tight convergence, keyframes
        by distance only (inserting them during fast turns corrupts the map)
        and a 17-keyframe submap.  On ACES it scores 0.081 m with the relations
        metric; its neighbours (submaps of 15 and 20 keyframes) 0.077 and
        0.086 m, smaller or larger submaps 0.12–0.45 m.
        """
        if name == "default":
            return cls()
        if name == "carmen":
            base = cls(voxel=0.0, keyframe_angle=np.inf, submap_keyframes=17)
            icp_cfg = base.icp.with_(
                eps_translation=1e-6, eps_rotation=1e-6, coarse_stride=1, fine_iterations=0
            )
            return replace(base, icp=icp_cfg)
        raise ValueError(f"unknown odometry preset {name!r}; use 'default' or 'carmen'")


@dataclass
class LidarOdometryResult:
    """Outcome of :func:`lidar_odometry`.

    Attributes
    ----------
    trajectory : Trajectory
        ``base_link`` in the odometry frame at every scan time.
    poses : (N, 3) float
        The same poses ``[x, y, yaw]``.
    rmse : (N,) float
        Registration RMSE of each scan (NaN for the first and for fallbacks), metres.
    iterations : (N,) int
    fallback : (N,) bool
        Scans whose registration failed and that took the prediction instead.
    reasons : dict
        Scan index → why its registration was not used.
    n_keyframes : int
    elapsed : float
        Wall-clock seconds spent.
    cpu_elapsed : float
        CPU seconds spent by this process (not inflated by other processes).
    config : OdometryConfig
    """

    trajectory: Trajectory
    poses: np.ndarray
    rmse: np.ndarray
    iterations: np.ndarray
    fallback: np.ndarray
    reasons: dict
    n_keyframes: int
    elapsed: float
    cpu_elapsed: float
    config: OdometryConfig

    @property
    def realtime_factor(self) -> float:
        """Recording duration over wall-clock processing time."""
        return self.trajectory.duration / self.elapsed if self.elapsed > 0 else float("inf")

    @property
    def cpu_realtime_factor(self) -> float:
        """Recording duration over CPU processing time."""
        return self.trajectory.duration / self.cpu_elapsed if self.cpu_elapsed > 0 else float("inf")


def odom_at(odom: OdometryStream, stamps: ArrayLike) -> np.ndarray:
    """Wheel-odometry poses ``(N, 3)`` at ``stamps``: linear in x, y and (unwrapped) yaw, held at the ends."""
    t = np.asarray(stamps, dtype=float)
    if len(odom) == 0:
        raise RecordingError(f"odometry {odom.topic}: no messages")
    if len(odom) == 1:
        return np.repeat(odom.poses[:1], len(t), axis=0)
    yaw = np.unwrap(odom.poses[:, 2])
    out = np.column_stack(
        [
            np.interp(t, odom.stamps, odom.poses[:, 0]),
            np.interp(t, odom.stamps, odom.poses[:, 1]),
            np.interp(t, odom.stamps, yaw),
        ]
    )
    out[:, 2] = geo.wrap_angle(out[:, 2])
    return out


class _LocalMap:
    """Keyframe points (odometry frame) as one prepared ICP target.

    The map holds the last ``n_keyframes`` keyframes and, with ``radius > 0``,
    every older keyframe taken within ``radius`` metres of the newest one.
    """

    def __init__(self, n_keyframes: int, voxel: float, radius: float = 0.0, normal_k: int = 7) -> None:
        self.recent: deque[int] = deque(maxlen=n_keyframes)
        self.points: list[np.ndarray] = []
        self.poses: list[np.ndarray] = []
        self.voxel = voxel
        self.radius = radius
        self.normal_k = normal_k
        self.target: ICPTarget | None = None

    def add(self, points_world: np.ndarray, pose: np.ndarray) -> None:
        self.points.append(points_world)
        self.poses.append(np.asarray(pose[:2], dtype=float))
        self.recent.append(len(self.points) - 1)
        use = set(self.recent)
        if self.radius > 0 and len(self.poses) > len(self.recent):
            old = np.array(self.poses[: -len(self.recent)])
            near = np.flatnonzero(np.hypot(*(old - pose[:2]).T) <= self.radius)
            use.update(near.tolist())
        pts = np.vstack([self.points[i] for i in sorted(use)])
        if self.voxel > 0:
            pts = voxel_downsample(pts, self.voxel)
        self.target = ICPTarget(pts)


def lidar_odometry(
    scans: ScanStream,
    *,
    odom_poses: ArrayLike | None = None,
    mount: ArrayLike | None = None,
    config: OdometryConfig | None = None,
    progress: bool = False,
    name: str = "lidar odometry",
    frame_id: str = "odom",
) -> LidarOdometryResult:
    """Lidar odometry over every scan of a stream.

    Parameters
    ----------
    scans : ScanStream
        ``ranges (N, B)``, ``angles (B,)``, ``stamps (N,)``.
    odom_poses : (N, 3) float, optional
        Wheel-odometry pose of ``base_link`` at each scan time (see
        :func:`odom_at`); used as the prior when ``config.prior`` allows.
    mount : pose (3,) or 4×4, optional
        ``T_base_laser``; identity when omitted.
    config : OdometryConfig, optional
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    LidarOdometryResult
    """
    cfg = config or OdometryConfig()
    n = len(scans)
    if n < 2:
        raise RecordingError(f"scan stream {scans.topic}: {n} scans, lidar odometry needs at least 2")
    if odom_poses is not None:
        odom_poses = np.asarray(odom_poses, dtype=float).reshape(-1, 3)
        if len(odom_poses) != n:
            raise ValueError(f"{len(odom_poses)} odometry poses for {n} scans")
    use_odom = odom_poses is not None and cfg.prior in ("auto", "odom")
    if cfg.prior == "odom" and odom_poses is None:
        raise RecordingError(f"scan stream {scans.topic}: prior 'odom' asked for but no wheel odometry given")
    mnt = mount_pose(mount)
    rmax = min(scans.range_max, cfg.max_range)

    def points(k: int) -> np.ndarray:
        pts = ranges_to_points(scans.ranges[k], scans.angles, scans.range_min, rmax)
        if cfg.stride > 1:
            pts = pts[:: cfg.stride]
        if cfg.voxel > 0:
            pts = voxel_downsample(pts, cfg.voxel)
        return to_base(pts, mnt)

    t0 = time.perf_counter()
    c0 = time.process_time()
    poses = np.zeros((n, 3))
    poses[0] = odom_poses[0] if use_odom else 0.0
    rmse = np.full(n, np.nan)
    iters = np.zeros(n, dtype=int)
    fallback = np.zeros(n, dtype=bool)
    reasons: dict[int, str] = {}
    velocity = np.zeros(3)  # last increment, base frame of the previous pose
    info = None
    if min(cfg.prior_sigma) > 0 and cfg.icp.method == "p2l":
        sxy, syaw = cfg.prior_sigma
        info = cfg.scan_sigma**2 * np.diag([1 / sxy**2, 1 / sxy**2, 1 / syaw**2])

    prev_pts = points(0)
    prev_target = ICPTarget(prev_pts, ordered=True) if cfg.mode == "scan2scan" else None
    local = _LocalMap(cfg.submap_keyframes, cfg.map_voxel, cfg.submap_radius)
    if cfg.mode == "scan2map":
        local.add(geo.transform_points(poses[0], prev_pts), poses[0])
    key_pose = poses[0].copy()
    n_key = 1

    iterator = range(1, n)
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, desc=name, unit="scan")
    for k in iterator:
        if use_odom:
            delta = geo.relative(odom_poses[k - 1], odom_poses[k])
        elif cfg.prior == "none":
            delta = np.zeros(3)
        else:
            delta = velocity
        guess = geo.compose(poses[k - 1], delta)
        # a second start from the constant-velocity prediction when it disagrees with the wheels
        starts = [delta]
        if use_odom and cfg.multi_start:
            gap = geo.relative(delta, velocity)
            if np.hypot(gap[0], gap[1]) > 0.02 or abs(gap[2]) > np.radians(1.0):
                starts.append(velocity)
        pts = points(k)
        try:
            if cfg.mode == "scan2scan" and (prev_target is None or len(prev_target) < cfg.icp.min_points):
                raise RegistrationError(f"previous scan has {len(prev_pts)} usable points")
            best = None
            for d0 in starts:
                if cfg.mode == "scan2scan":
                    pri = None if info is None else (delta, info)
                    r = icp(pts, prev_target, d0, cfg.icp, prior=pri)
                    e = geo.compose(poses[k - 1], r.pose)
                else:
                    pri = None if info is None else (guess, info)
                    r = icp(pts, local.target, geo.compose(poses[k - 1], d0), cfg.icp, prior=pri)
                    e = r.pose
                # more inliers wins; the RMSE breaks ties
                if best is None or (r.n_inliers, -r.rmse) > (best[0].n_inliers, -best[0].rmse):
                    best = (r, e)
            res, est = best
            if (res.degenerate and info is None) or (not res.converged and res.reason and not res.degenerate):
                raise RegistrationError(res.reason or "did not converge")
            if np.hypot(*(est[:2] - guess[:2])) > cfg.max_correction:
                raise RegistrationError(
                    f"correction {np.hypot(*(est[:2] - guess[:2])):.2f} m exceeds {cfg.max_correction} m"
                )
            poses[k] = est
            rmse[k] = res.rmse
            iters[k] = res.iterations
        except RegistrationError as exc:
            poses[k] = guess
            fallback[k] = True
            reasons[k] = str(exc)
        velocity = geo.relative(poses[k - 1], poses[k])
        if cfg.mode == "scan2scan":
            prev_pts = pts
            prev_target = ICPTarget(pts, ordered=True) if len(pts) >= 3 else None
        else:
            moved = geo.relative(key_pose, poses[k])
            if np.hypot(moved[0], moved[1]) >= cfg.keyframe_distance or abs(moved[2]) >= cfg.keyframe_angle:
                if len(pts) >= 3:
                    local.add(geo.transform_points(poses[k], pts), poses[k])
                    key_pose = poses[k].copy()
                    n_key += 1
    elapsed = time.perf_counter() - t0
    cpu = time.process_time() - c0
    traj = Trajectory.from_se2(scans.stamps, poses, frame_id=frame_id, name=name)
    traj.meta.update({"config": cfg.to_dict(), "fallbacks": int(fallback.sum())})
    return LidarOdometryResult(traj, poses, rmse, iters, fallback, reasons, n_key, elapsed, cpu, cfg)


def odometry_from_recording(
    rec,
    *,
    topic: str | None = None,
    config: OdometryConfig | None = None,
    progress: bool = False,
    use_odometry: bool = True,
) -> LidarOdometryResult:
    """:func:`lidar_odometry` over a :class:`~lego_slam.io.Recording`.

    Picks the scan stream (``topic`` or the primary one), the wheel odometry
    prior (``rec.odom()`` for bags, the ``FLASER`` pose fields for CARMEN logs)
    and the laser mount (``rec.tf.lookup("base_link", laser_frame)`` when the
    recording has it, else identity).
    """
    scans = rec.scan(topic)
    odom_poses = None
    if use_odometry:
        if scans.poses is not None:
            odom_poses = scans.poses
        elif rec.odometry:
            odom_poses = odom_at(rec.odom(), scans.stamps)
    mount = None
    try:
        if scans.frame_id and "base_link" in rec.tf.frames():
            mount = rec.tf.lookup("base_link", scans.frame_id)
    except RecordingError:
        mount = None
    frame = "odom"
    return lidar_odometry(
        scans, odom_poses=odom_poses, mount=mount, config=config, progress=progress, frame_id=frame
    )
