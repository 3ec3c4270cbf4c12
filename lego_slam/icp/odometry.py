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

Wheel self-calibration: over segments of wheel motion (``calibration_segment``)
whose registrations all succeeded and were well constrained, the lidar's
increment is compared with the wheels' (:mod:`lego_slam.odometry.self_calibration`);
the resulting wheel scale and rotation scale are always reported
(:attr:`LidarOdometryResult.wheel_scale`), and with ``wheel_calibration`` the
prior of every later registration uses the corrected wheel increments.  That
matters wherever the prior decides: fallbacks, and the directions a degenerate
scan (a corridor) leaves open.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from ..core import geometry as geo
from ..core.errors import RecordingError, RegistrationError
from ..core.trajectory import Trajectory
from ..io.frames import robot_scans
from ..io.types import OdometryStream, ScanStream
from ..odometry.self_calibration import WheelScale, WheelScaleEstimator
from .config import ICPConfig
from .core import ICPTarget, icp
from .scan import mount_pose, ranges_to_points, to_base, voxel_downsample

__all__ = [
    "LidarOdometryConfig",
    "LidarOdometry",
    "OdometryStep",
    "LidarOdometryResult",
    "lidar_odometry",
    "odometry_from_recording",
    "odom_at",
]

MODES = ("scan2scan", "scan2map")
PRIORS = ("auto", "odom", "constant_velocity", "none")


@dataclass(frozen=True)
class LidarOdometryConfig:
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
    wheel_calibration : bool
        Correct the wheel-odometry prior by the online wheel scale and
        rotation scale once ``calibration_min_segments`` segments were seen.
    calibration_segment : (float, float)
        Wheel translation (metres) or rotation (radians) that closes a
        calibration segment; half of each is the least a segment needs to
        enter the translation or rotation fit.
    calibration_min_segments : int
        Segments each fit needs before its factor is applied.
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
    wheel_calibration: bool = False
    calibration_segment: tuple[float, float] = (0.3, 0.3)
    calibration_min_segments: int = 10

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"LidarOdometryConfig.mode must be one of {MODES}, got {self.mode!r}")
        if self.prior not in PRIORS:
            raise ValueError(f"LidarOdometryConfig.prior must be one of {PRIORS}, got {self.prior!r}")
        if self.submap_keyframes < 1:
            raise ValueError("LidarOdometryConfig.submap_keyframes must be >= 1")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def preset(cls, name: str) -> LidarOdometryConfig:
        """Named settings: ``"default"`` (dense URG scans, e.g. the kit's bags) or ``"carmen"``.

        ``"carmen"`` suits 180-beam, 1° SICK logs with a lagging wheel prior
        (ACES): no voxel filter, no coarse stage, tight convergence, keyframes
        by distance only (inserting them during fast turns corrupts the map)
        and a 17-keyframe submap.  How it scores on ACES, and how the score moves
        with the submap size, is in ``docs/benchmarks/icp.md``.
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
    config : LidarOdometryConfig
    wheel_scale : WheelScale
        Online wheel calibration at the end of the recording (NaN factors
        without wheel odometry or enough well-constrained motion).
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
    config: LidarOdometryConfig
    wheel_scale: WheelScale = field(default_factory=WheelScale)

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


@dataclass
class OdometryStep:
    """Outcome of one :meth:`LidarOdometry.add`.

    Attributes
    ----------
    pose : (3,) float — ``[x, y, yaw]`` of ``base_link`` in the odometry frame
    rmse : float — registration RMSE, metres (NaN for the first scan and fallbacks)
    iterations : int
    fallback : bool — the registration failed and the prediction was taken
    reason : str — why (empty otherwise)
    keyframe : bool — the scan became a keyframe of the local map
    seconds : float — wall-clock processing time of the step
    """

    pose: np.ndarray
    rmse: float
    iterations: int
    fallback: bool
    reason: str
    keyframe: bool
    seconds: float


class LidarOdometry:
    """Incremental lidar odometry: one scan at a time, the loop of :func:`lidar_odometry`.

    Keeps the state between scans (previous pose and wheel-odometry pose,
    velocity, keyframe pose, previous scan or local map).  :func:`lidar_odometry`
    is this class over a whole stream, and the live ``icp_odometry`` node feeds
    it one ``LaserScan`` at a time, so both give the same trajectory.

    Parameters
    ----------
    config : LidarOdometryConfig, optional
    mount : pose (3,) or 4×4, optional
        ``T_base_laser``; identity when omitted.

    Notes
    -----
    The prior of scan ``k`` is the wheel-odometry increment when ``odom_pose``
    was given for scans ``k-1`` and ``k`` (and ``config.prior`` is ``auto`` or
    ``odom``), otherwise the constant-velocity prediction (or none, for
    ``prior="none"``).

    Examples
    --------
    >>> import numpy as np
    >>> angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    >>> lo = LidarOdometry()
    >>> [float(v) for v in lo.add(np.full(360, 2.0), angles, 0.1, 5.0, [1.0, 2.0, 0.5]).pose]
    [1.0, 2.0, 0.5]
    >>> lo.n_scans, lo.n_keyframes
    (1, 1)
    """

    def __init__(self, config: LidarOdometryConfig | None = None, mount: ArrayLike | None = None) -> None:
        self.config = cfg = config or LidarOdometryConfig()
        self.mount = mount_pose(mount)
        self.n_scans = 0
        self.n_keyframes = 0
        self.n_fallbacks = 0
        self.pose: np.ndarray | None = None
        self._prev_odom: np.ndarray | None = None
        self._velocity = np.zeros(3)  # last increment, base frame of the previous pose
        self._prev_pts: np.ndarray | None = None
        self._prev_target: ICPTarget | None = None
        self._local = _LocalMap(cfg.submap_keyframes, cfg.map_voxel, cfg.submap_radius)
        self._key_pose: np.ndarray | None = None
        self._info = None  # information of the Gaussian prior of each registration (prior_sigma)
        d_seg, a_seg = cfg.calibration_segment
        self.calibration = WheelScaleEstimator(d_seg / 2, a_seg / 2)
        self._segment: tuple[np.ndarray, np.ndarray, bool] | None = None  # (odom, pose, clean) at its start
        if min(cfg.prior_sigma) > 0 and cfg.icp.method == "p2l":
            sxy, syaw = cfg.prior_sigma
            self._info = cfg.scan_sigma**2 * np.diag([1 / sxy**2, 1 / sxy**2, 1 / syaw**2])

    def points(self, ranges: ArrayLike, angles: ArrayLike, range_min: float, range_max: float) -> np.ndarray:
        """The scan's points ``(M, 2)`` as registered: metres, ``base_link`` frame, strided and voxel-filtered."""
        cfg = self.config
        pts = ranges_to_points(
            np.asarray(ranges), np.asarray(angles), range_min, min(range_max, cfg.max_range)
        )
        if cfg.stride > 1:
            pts = pts[:: cfg.stride]
        if cfg.voxel > 0:
            pts = voxel_downsample(pts, cfg.voxel)
        return to_base(pts, self.mount)

    def add(
        self,
        ranges: ArrayLike,
        angles: ArrayLike,
        range_min: float,
        range_max: float,
        odom_pose: ArrayLike | None = None,
    ) -> OdometryStep:
        """Register the next scan; returns its pose (and how it was obtained).

        Parameters
        ----------
        ranges : (B,) float, metres, as recorded
        angles : (B,) float, radians, laser frame
        range_min, range_max : float, metres
        odom_pose : (3,) float, optional
            Wheel-odometry pose of ``base_link`` at this scan's time (see :func:`odom_at`).
        """
        t0 = time.perf_counter()
        cfg = self.config
        odom = None
        if odom_pose is not None and cfg.prior in ("auto", "odom"):
            odom = np.asarray(odom_pose, dtype=float).reshape(3)
        pts = self.points(ranges, angles, range_min, range_max)
        self.n_scans += 1
        if self.pose is None:  # the first scan starts the trajectory and the map
            self.pose = odom.copy() if odom is not None else np.zeros(3)
            self._prev_odom = odom
            self._prev_pts = pts
            usable = len(pts) >= cfg.icp.min_points  # an empty first scan must not become the map
            if cfg.mode == "scan2scan":
                self._prev_target = ICPTarget(pts, ordered=True) if usable else None
            elif usable:
                self._local.add(geo.transform_points(self.pose, pts), self.pose)
            self._key_pose = self.pose.copy()
            self.n_keyframes = int(usable)
            return OdometryStep(self.pose.copy(), np.nan, 0, False, "", usable, time.perf_counter() - t0)

        prev, velocity, info = self.pose, self._velocity, self._info
        with_odom = odom is not None and self._prev_odom is not None
        if with_odom:
            delta = self._wheel_prior(geo.relative(self._prev_odom, odom))
        elif cfg.prior == "none":
            delta = np.zeros(3)
        else:
            delta = velocity
        guess = geo.compose(prev, delta)
        # a second start from the constant-velocity prediction when it disagrees with the wheels
        starts = [delta]
        if with_odom and cfg.multi_start:
            gap = geo.relative(delta, velocity)
            if np.hypot(gap[0], gap[1]) > 0.02 or abs(gap[2]) > np.radians(1.0):
                starts.append(velocity)
        rmse, iters, fallback, reason = np.nan, 0, False, ""
        try:
            if cfg.mode == "scan2scan" and (
                self._prev_target is None or len(self._prev_target) < cfg.icp.min_points
            ):
                raise RegistrationError(f"previous scan has {len(self._prev_pts)} usable points")
            if cfg.mode == "scan2map" and self._local.target is None:
                raise RegistrationError("no map yet (every scan so far had too few usable points)")
            best = None
            for d0 in starts:
                if cfg.mode == "scan2scan":
                    pri = None if info is None else (delta, info)
                    r = icp(pts, self._prev_target, d0, cfg.icp, prior=pri)
                    e = geo.compose(prev, r.pose)
                else:
                    pri = None if info is None else (guess, info)
                    r = icp(pts, self._local.target, geo.compose(prev, d0), cfg.icp, prior=pri)
                    e = r.pose
                # more inliers wins; the RMSE breaks ties
                if best is None or (r.n_inliers, -r.rmse) > (best[0].n_inliers, -best[0].rmse):
                    best = (r, e, geo.compose(prev, d0))
            res, est, start = best
            # a degenerate registration is used when the prediction fills its open directions:
            # a Gaussian prior (prior_sigma) or solution remapping (the ICP's degeneracy_remap)
            filled = info is not None or res.remapped
            if (res.degenerate and not filled) or (not res.converged and res.reason and not res.degenerate):
                raise RegistrationError(res.reason or "did not converge")
            # the correction is how far the registration moved from the start it came from
            moved = float(np.hypot(*(est[:2] - start[:2])))
            if moved > cfg.max_correction:
                raise RegistrationError(f"correction {moved:.2f} m exceeds {cfg.max_correction} m")
            pose = est
            rmse, iters = float(res.rmse), int(res.iterations)
            constrained = not res.degenerate
        except RegistrationError as exc:
            pose, fallback, reason = guess, True, str(exc)
            self.n_fallbacks += 1
            constrained = False
        self._velocity = geo.relative(prev, pose)
        self.pose = np.asarray(pose, dtype=float)
        self._prev_odom = odom
        self._calibrate(odom, constrained)
        keyframe = False
        if cfg.mode == "scan2scan":
            self._prev_pts = pts
            self._prev_target = ICPTarget(pts, ordered=True) if len(pts) >= 3 else None
        else:
            moved = geo.relative(self._key_pose, self.pose)
            far = np.hypot(moved[0], moved[1]) >= cfg.keyframe_distance or abs(moved[2]) >= cfg.keyframe_angle
            if far or self._local.target is None:  # no map yet: the first usable scan starts it
                if len(pts) >= max(3, cfg.icp.min_points if self._local.target is None else 3):
                    self._local.add(geo.transform_points(self.pose, pts), self.pose)
                    self._key_pose = self.pose.copy()
                    self.n_keyframes += 1
                    keyframe = True
        return OdometryStep(
            self.pose.copy(), rmse, iters, fallback, reason, keyframe, time.perf_counter() - t0
        )

    @property
    def wheel_scale(self) -> WheelScale:
        """The online wheel calibration so far."""
        return self.calibration.estimate()

    def _wheel_prior(self, delta: np.ndarray) -> np.ndarray:
        """The wheel increment, corrected by the calibration once it has enough segments."""
        if not self.config.wheel_calibration:
            return delta
        ws, need = self.calibration.estimate(), self.config.calibration_min_segments
        return WheelScale(
            ws.scale if ws.n_translation >= need else np.nan,
            ws.rotation_scale if ws.n_rotation >= need else np.nan,
        ).correct(delta)

    def _calibrate(self, odom: np.ndarray | None, constrained: bool) -> None:
        """Grow the current calibration segment by one scan; close it once the wheels moved enough."""
        if odom is None:
            self._segment = None
            return
        if self._segment is None:
            self._segment = (odom, self.pose.copy(), True)
            return
        start_odom, start_pose, clean = self._segment
        clean = clean and constrained
        wheel = geo.relative(start_odom, odom)
        d_seg, a_seg = self.config.calibration_segment
        if np.hypot(wheel[0], wheel[1]) < d_seg and abs(wheel[2]) < a_seg:
            self._segment = (start_odom, start_pose, clean)
            return
        if clean:
            self.calibration.add(wheel, geo.relative(start_pose, self.pose))
        self._segment = (odom, self.pose.copy(), True)


def lidar_odometry(
    scans: ScanStream,
    *,
    odom_poses: ArrayLike | None = None,
    mount: ArrayLike | None = None,
    config: LidarOdometryConfig | None = None,
    progress: bool = False,
    name: str = "lidar odometry",
) -> LidarOdometryResult:
    """Lidar odometry over every scan of a stream (:class:`LidarOdometry` scan after scan).

    Parameters
    ----------
    scans : ScanStream
        ``ranges (N, B)``, ``angles (B,)``, ``stamps (N,)``.
    odom_poses : (N, 3) float, optional
        Wheel-odometry pose of ``base_link`` at each scan time (see
        :func:`odom_at`); used as the prior when ``config.prior`` allows.
    mount : pose (3,) or 4×4, optional
        ``T_base_laser``; identity when omitted.
    config : LidarOdometryConfig, optional
    progress : bool
        Show a tqdm progress bar.
    name : str
        Name of the trajectory (and of the progress bar).

    Returns
    -------
    LidarOdometryResult
        Its trajectory is ``base_link`` in ``odom`` (the frame of the first scan's pose).
    """
    cfg = config or LidarOdometryConfig()
    n = len(scans)
    if n < 2:
        raise RecordingError(f"scan stream {scans.topic}: {n} scans, lidar odometry needs at least 2")
    if odom_poses is not None:
        odom_poses = np.asarray(odom_poses, dtype=float).reshape(-1, 3)
        if len(odom_poses) != n:
            raise ValueError(f"{len(odom_poses)} odometry poses for {n} scans")
    if cfg.prior == "odom" and odom_poses is None:
        raise RecordingError(f"scan stream {scans.topic}: prior 'odom' asked for but no wheel odometry given")
    t0 = time.perf_counter()
    c0 = time.process_time()
    odometry = LidarOdometry(cfg, mount)
    poses = np.zeros((n, 3))
    rmse = np.full(n, np.nan)
    iters = np.zeros(n, dtype=int)
    fallback = np.zeros(n, dtype=bool)
    reasons: dict[int, str] = {}
    iterator = range(n)
    if progress:
        from tqdm.auto import tqdm  # slow to import: only with a progress bar

        iterator = tqdm(iterator, desc=name, unit="scan")
    for k in iterator:
        step = odometry.add(
            scans.ranges[k], scans.angles, scans.range_min, scans.range_max,
            None if odom_poses is None else odom_poses[k],
        )  # fmt: skip
        poses[k], rmse[k], iters[k], fallback[k] = step.pose, step.rmse, step.iterations, step.fallback
        if step.fallback:
            reasons[k] = step.reason
    elapsed = time.perf_counter() - t0
    cpu = time.process_time() - c0
    traj = Trajectory.from_se2(scans.stamps, poses, frame_id="odom", name=name)
    ws = odometry.wheel_scale
    traj.meta.update({"config": cfg.to_dict(), "fallbacks": int(fallback.sum()), "wheel_scale": ws.to_dict()})
    return LidarOdometryResult(
        traj, poses, rmse, iters, fallback, reasons, odometry.n_keyframes, elapsed, cpu, cfg, ws
    )


def odometry_from_recording(
    rec,
    *,
    topic: str | None = None,
    config: LidarOdometryConfig | None = None,
    progress: bool = False,
    use_odometry: bool = True,
) -> LidarOdometryResult:
    """:func:`lidar_odometry` over a :class:`~lego_slam.io.Recording`.

    Picks the scan stream (``topic`` or the primary one), the wheel odometry
    prior (``rec.odom()`` for bags, the ``FLASER`` pose fields for CARMEN logs)
    and the laser mount: the recording's TF chain from its base frame to the laser, a laser
    upside down turned upright (:func:`lego_slam.io.frames.robot_scans`); none for a log
    without TF.

    Raises
    ------
    RecordingError
        The recording has TF but no chain from its base frame to the laser.
    """
    scans, mount = robot_scans(rec, rec.scan(topic))
    odom_poses = None
    if use_odometry:
        if scans.poses is not None:
            odom_poses = scans.poses
        elif rec.odometry:
            odom_poses = odom_at(rec.odom(), scans.stamps)
    return lidar_odometry(scans, odom_poses=odom_poses, mount=mount, config=config, progress=progress)
