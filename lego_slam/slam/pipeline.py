"""The whole lidar SLAM pipeline over a recording: lidar odometry → keyframe pose graph → map.

:func:`run_slam` chains the kit's pieces the way ``lego-slam slam``, the
comparison and the ACES benchmark use them:

1. a front end: scan-to-map lidar odometry
   (:func:`lego_slam.icp.odometry.odometry_from_recording`, seeded by wheel odometry
   where the recording has it), or — on a robot with wheel encoders and a gyro —
   the wheel odometry with the gyro's heading (:func:`lego_slam.odometry.gyro.fuse_heading`);
2. keyframe pose-graph SLAM (:func:`lego_slam.posegraph.slam.posegraph_slam`) with the
   front end's increments as edges and ICP-verified loop closures;
3. every scan's pose from its keyframe (``SlamResult.dense_poses``), and the
   occupancy grid of the scans at those poses (:func:`lego_slam.grid.build_map`).

:func:`default_config` picks the settings for a recording: the CARMEN preset is
the one of the ACES benchmark (``tests/benchmarks/bench_slam.py``); the bag preset
suits the URG in a small room (a 240° scan of a 5 × 4 m room shares only part
of its points with a scan 1.5 m away, so the loop-closure inlier test asks for
30 % of them).

Which front end: ``front_end="auto"`` takes wheels + gyro when the recording has
joint states, an IMU and a robot profile for its wheel joints (the kit's EV3 bags;
:mod:`lego_slam.io.robots`), lidar odometry otherwise (CARMEN logs, the ROS 1 demo
bag, a robot whose joints no profile knows: then seeded by its own ``/odom``, and
:attr:`SlamRun.notes` says so).  The laser's mount is the recording's TF chain from
the robot's base frame (:mod:`lego_slam.io.frames`; a laser upside down is turned
upright first).  On the kit's bags the gyro-fused odometry is the
better local estimate, and the pose graph closes its loops with the lidar (the
figures: ``docs/benchmarks/slam.md``, :mod:`lego_slam.report.comparison`).

The SLAM trajectory (:attr:`SlamRun.trajectory`, what ``lego-slam slam`` writes) is the
optimised one: ``base_link`` in frame ``map``; ``map`` coincides with
the lidar odometry's ``odom`` frame at the first scan, and ``map → odom`` at
every scan is :meth:`SlamRun.map_to_odom`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..core.errors import RecordingError
from ..core.geometry import compose, inverse
from ..core.trajectory import Trajectory, dropped_line, increasing_index
from ..grid import GridSpec, MappingConfig, SensorModel, build_map, scan_poses
from ..icp import ICPConfig
from ..icp.odometry import LidarOdometryConfig, LidarOdometryResult, lidar_odometry, odom_at
from ..icp.scan import mount_pose, ranges_to_points, remove_veiling, to_base, voxel_downsample
from ..io.frames import laser_mount, mount_note, robot_scans
from ..io.robots import profile_for_recording
from ..odometry import DiffDriveParams, WheelReadings
from ..odometry.gyro import GyroReadings, fuse_heading, imu_yaw
from ..posegraph.slam import SlamConfig, SlamResult, posegraph_slam

FRONT_ENDS = ("auto", "lidar", "wheel+gyro")

__all__ = [
    "PipelineConfig",
    "SlamRun",
    "default_config",
    "keyframe_points",
    "choose_front_end",
    "laser_mount",
    "mount_note",
    "odometry_prior",
    "robot_scans",
    "run_slam",
    "slam_map",
    "usable_scans",
    "wheel_gyro_odometry",
]

#: lidar odometry of the ACES benchmark, spelled out so the figure does not move with the defaults
CARMEN_ODOMETRY = LidarOdometryConfig(
    mode="scan2map",
    prior="auto",
    max_range=30.0,
    stride=1,
    voxel=0.05,
    keyframe_distance=0.3,
    keyframe_angle=0.2,
    submap_keyframes=10,
    submap_radius=0.0,
    map_voxel=0.04,
    max_correction=0.5,
    # a second start from the constant-velocity prediction when the wheels disagree with it: the
    # wheel increments of CSAIL's log jump by tens of degrees between two scans at times
    multi_start=True,
    prior_sigma=(0.0, 0.0),
    icp=ICPConfig(
        method="p2l",
        correspondence="unique",
        max_distance=0.3,
        trim_fraction=1.0,
        # a Cauchy loss at 10 cm: moving people and clutter in a wide gate no longer pull the match
        robust="cauchy",
        robust_scale=0.10,
        max_iterations=30,
        normal_k=15,
        eps_translation=1e-4,
        eps_rotation=1e-4,
        min_points=10,
        coarse_stride=1,
        fine_iterations=0,
    ),
)
#: pose graph of the ACES benchmark (the pose-graph helper's settings, bench_posegraph.py)
CARMEN_SLAM = SlamConfig(
    keyframe_distance=0.3,
    keyframe_rotation=float(np.deg2rad(15.0)),
    loop_max_distance=2.0,
    loop_max_per_node=2,
    loop_min_inlier_fraction=0.5,
    optimize_every=10,
    odometry_edges="odometry",
    odometry_sigma=(0.02, 0.02, float(np.deg2rad(0.5))),
    loop_path_growth=0.01,
    loop_max_radius=4.0,
    loop_icp=ICPConfig(max_distance=1.0),
    loop_max_rmse=0.06,
    loop_max_correction=(4.0, 0.6),
    loop_min_gap=10,
    # ICP covariances are optimistic; with hundreds of closures the floor keeps them from
    # overruling the local odometry
    loop_sigma_floor=(0.02, 0.02, float(np.deg2rad(1.0))),
    # a 180° laser revisiting a corridor crossing at a right angle shares too few points with any
    # one earlier scan; the earlier keyframe's neighbours in time show the place from all sides
    loop_submap=5,
    # a loop registration that fails from the drifted guess gets a second try with a 3 m basin
    loop_wide_icp=ICPConfig(max_distance=3.0),
)
#: pose graph for the URG in a small room (the bundled bags): the gyro-fused odometry is trusted
#: more in heading (0.2° per keyframe step) than a loop closure (floor 2 cm / 2°), which keeps
#: the map's heading the gyro's (see docs/benchmarks/slam.md)
BAG_SLAM = SlamConfig(
    keyframe_distance=0.3,
    keyframe_rotation=float(np.deg2rad(15.0)),
    optimize_every=10,
    odometry_edges="odometry",
    odometry_sigma=(0.01, 0.01, float(np.deg2rad(0.2))),
    # the wheels' scale from the lidar edges: a wheel radius 1 % off no longer makes the map 1 % large
    odometry_scale="estimate",
    loop_sigma_floor=(0.02, 0.02, float(np.deg2rad(2.0))),
    loop_max_distance=2.0,
    loop_min_gap=5,
    loop_max_per_node=3,
    loop_icp=ICPConfig(max_distance=1.0),
    loop_min_inlier_fraction=0.3,
    loop_max_rmse=0.04,
)


@dataclass(frozen=True)
class PipelineConfig:
    """Parameters of :func:`run_slam`.

    Attributes
    ----------
    front_end : {"auto", "lidar", "wheel+gyro"}
        Source of the pose graph's odometry edges (see the module docstring).
    odometry : LidarOdometryConfig
        Lidar odometry (``front_end="lidar"``).
    slam : SlamConfig
        Keyframe pose graph (back end).  Its ``odometry_scale="estimate"`` (wheel
        self-calibration) applies to the wheel front end only: a lidar odometry's
        lengths are the lidar's already.
    voxel : float
        Voxel filter of the keyframe scans given to the pose graph, metres.
    max_range : float
        Beams beyond this are not used by the pose graph, metres.
    veiling_angle : float
        Radians: beams whose point lines up with a neighbour's within this angle of
        the beam are dropped before anything else sees the scan — the mixed pixels a
        laser reports at depth edges (:func:`lego_slam.icp.scan.remove_veiling`); 0 keeps them.
    base_frame : str, optional
        The robot's base frame (default: found in the TF tree, see :func:`laser_mount`).
    robot : str, optional
        Robot profile name or file for the wheel joints and geometry (default: the
        profile whose joint names the recording holds, see :mod:`lego_slam.io.robots`).
    odom_topic, joints_topic : str, optional
        The ``nav_msgs/Odometry`` and ``sensor_msgs/JointState`` topics (default: the only one).
    """

    front_end: str = "auto"
    odometry: LidarOdometryConfig = field(default_factory=LidarOdometryConfig)
    slam: SlamConfig = BAG_SLAM
    voxel: float = 0.03
    max_range: float = 30.0
    # mixed pixels pull scan matching along the streaks they form: every URG user filters them
    veiling_angle: float = float(np.deg2rad(10.0))
    base_frame: str | None = None
    robot: str | None = None
    odom_topic: str | None = None
    joints_topic: str | None = None

    def to_dict(self) -> dict:
        """Plain types only (YAML-safe): tuples become lists, nested configs dicts."""

        def plain(v):
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            if isinstance(v, list | tuple):
                return [plain(x) for x in v]
            if isinstance(v, np.generic):
                return v.item()
            return v

        return plain(asdict(self))

    def __post_init__(self) -> None:
        if self.front_end not in FRONT_ENDS:
            raise ValueError(f"PipelineConfig.front_end must be one of {FRONT_ENDS}, got {self.front_end!r}")


def default_config(rec) -> PipelineConfig:
    """Settings for a recording: the ACES preset for CARMEN logs, the room preset otherwise."""
    if rec.format == "carmen":
        return PipelineConfig(odometry=CARMEN_ODOMETRY, slam=CARMEN_SLAM, voxel=0.05, veiling_angle=0.0)
    return PipelineConfig()


@dataclass
class SlamRun:
    """What :func:`run_slam` returns.

    Attributes
    ----------
    trajectory : Trajectory
        ``base_link`` in ``map`` at every scan (optimised keyframes + odometry between).
    odometry : Trajectory
        The front end: ``base_link`` in ``odom`` at every scan.
    front_end : str
        ``"lidar"`` or ``"wheel+gyro"``.
    lidar : LidarOdometryResult or None
        The lidar odometry, when it was the front end.
    slam : SlamResult
        The pose graph.
    config : PipelineConfig
    elapsed : dict
        Wall seconds of ``"odometry"`` (front end) and ``"posegraph"`` (points + graph + loops +
        optimisation).
    index : (N,) int
        Which scans of the recording's stream were used (see :func:`usable_scans`).
    notes : list of str
        What the run chose for the user to know (scans dropped because their stamps go
        backwards, a front end other than asked for, a laser taken at the base origin).
    """

    trajectory: Trajectory
    odometry: Trajectory
    front_end: str
    lidar: LidarOdometryResult | None
    slam: SlamResult
    config: PipelineConfig
    elapsed: dict
    index: np.ndarray
    notes: list = field(default_factory=list)

    def scans(self, rec, topic: str | None = None):
        """The recording's scan stream restricted to the scans of this run."""
        s = rec.scan(topic)
        return s if len(self.index) == len(s) else _ScanView(rec, s.topic, self.index).scan()

    @property
    def poses(self) -> np.ndarray:
        """(N, 3) ``[x, y, yaw]`` of ``base_link`` in ``map``."""
        return self.trajectory.se2

    def map_to_odom(self) -> np.ndarray:
        """(N, 3) pose of ``odom`` in ``map`` at every scan: ``T_map_base · inv(T_odom_base)``."""
        return compose(self.poses, inverse(self.odometry.se2))

    @property
    def wall_time(self) -> float:
        return float(sum(self.elapsed.values()))


def keyframe_points(scans, mount, *, voxel: float, max_range: float) -> list[np.ndarray]:
    """Every scan's usable points in ``base_link`` (voxel-filtered), metres.

    Parameters
    ----------
    scans : ScanStream
    mount : (4, 4), (3,) or None — ``T_base_laser``
    voxel, max_range : float, metres
    """
    rmax = min(scans.range_max, max_range)
    m = mount_pose(mount)
    out = []
    for r in scans.ranges:
        p = to_base(ranges_to_points(r, scans.angles, scans.range_min, rmax), m)
        out.append(voxel_downsample(p, voxel) if voxel > 0 else p)
    return out


def run_slam(
    rec,
    *,
    topic: str | None = None,
    config: PipelineConfig | None = None,
    progress: bool = False,
    n_scans: int | None = None,
) -> SlamRun:
    """Lidar odometry + pose-graph SLAM over a :class:`~lego_slam.io.Recording`.

    Parameters
    ----------
    rec : Recording
    topic : str, optional
        Scan topic (default: the primary one).
    config : PipelineConfig, optional
        Default :func:`default_config` of ``rec``.
    progress : bool
        tqdm bars for the odometry and the pose graph.
    n_scans : int, optional
        Use only the first ``n_scans`` scans (quick runs).

    Raises
    ------
    RecordingError
        No scans; PoseGraphError / RegistrationError from the stages.
    """
    cfg = config or default_config(rec)
    scans = rec.scan(topic)
    if len(scans) < 2:
        raise RecordingError(f"{rec.path}: {scans.topic} has {len(scans)} scan(s); SLAM needs at least 2")
    index = usable_scans(scans.stamps, n_scans)
    n_used = min(len(scans), n_scans or len(scans))
    stamp_notes = [] if len(index) == n_used else [
        dropped_line(f"{rec.path.name} {scans.topic}", n_used - len(index), n_used, "scans")
    ]  # fmt: skip
    if len(index) < len(scans):
        rec = _ScanView(rec, scans.topic, index)
        scans = rec.scan(scans.topic)
    front, notes = choose_front_end(rec, cfg)
    notes = stamp_notes + notes
    note = mount_note(rec, scans, cfg.base_frame)
    notes += [note] if note else []
    upright, mount = robot_scans(rec, scans, cfg.base_frame)
    upright = remove_veiling(upright, cfg.veiling_angle)
    t0 = time.perf_counter()
    lo = None
    if front == "lidar":
        prior = odometry_prior(rec, scans, cfg.odom_topic)
        lo = lidar_odometry(upright, odom_poses=prior, mount=mount, config=cfg.odometry, progress=progress)
        odo = lo.trajectory
    else:
        odo = wheel_gyro_odometry(rec, scans.stamps, robot=cfg.robot, joints_topic=cfg.joints_topic)
    t1 = time.perf_counter()
    pts = keyframe_points(upright, mount, voxel=cfg.voxel, max_range=cfg.max_range)
    graph_cfg = cfg.slam if front == "wheel+gyro" else replace(cfg.slam, odometry_scale="fixed")
    res = posegraph_slam(pts, odo.se2, scans.stamps, config=graph_cfg, progress=progress)
    dense = res.dense_poses(odo.se2)
    t2 = time.perf_counter()
    traj = Trajectory.from_se2(
        scans.stamps, dense, frame_id="map", child_frame_id="base_link", name="pose-graph SLAM"
    )
    elapsed = {"odometry": t1 - t0, "posegraph": t2 - t1}
    return SlamRun(traj, odo, front, lo, res, cfg, elapsed, index, notes)


def choose_front_end(rec, cfg: PipelineConfig) -> tuple[str, list[str]]:
    """The front end ``run_slam`` uses and, when it is not the one asked for, why.

    ``"auto"``: wheels + gyro when the recording has joint states, an IMU and a robot
    profile for its wheel joints; else lidar odometry, seeded by the robot's own
    ``/odom`` where it has one.  Forcing ``"wheel+gyro"`` on joints no profile knows is
    an error listing the joint names.
    """
    if cfg.front_end == "lidar":
        return "lidar", []
    if cfg.front_end == "wheel+gyro":
        profile_for_recording(rec, cfg.robot, cfg.joints_topic)
        return "wheel+gyro", []
    if not (rec.joint_states and rec.imu):
        return "lidar", []
    try:
        profile_for_recording(rec, cfg.robot, cfg.joints_topic)
    except RecordingError as exc:
        if cfg.robot is not None:
            raise
        seed = f"seeded by {rec.odom(cfg.odom_topic).topic}" if rec.odometry else "without a wheel prior"
        return "lidar", [f"wheel joints not used ({exc}); lidar odometry {seed} instead"]
    return "wheel+gyro", []


def odometry_prior(rec, scans, topic: str | None = None) -> np.ndarray | None:
    """The robot's own odometry at every scan (``(N, 3)``): the log's pose fields or ``/odom``; None without."""
    if scans.poses is not None:
        return scans.poses
    if rec.odometry:
        return odom_at(rec.odom(topic), scans.stamps)
    return None


def usable_scans(stamps: np.ndarray, n_scans: int | None = None) -> np.ndarray:
    """Indices of the scans SLAM uses: the first ``n_scans``, without those stamped at or before an earlier one.

    The kit's rule for every command (:func:`lego_slam.core.trajectory.increasing_index`):
    scans are processed in log order, and a scan whose stamp is not after the previous
    kept one is dropped; :func:`run_slam` puts the count in :attr:`SlamRun.notes`.
    CARMEN's Intel log has ``FLASER`` lines whose ``ipc_timestamp`` runs backwards.
    """
    return increasing_index(np.asarray(stamps, dtype=float)[:n_scans])


def wheel_gyro_odometry(
    rec, stamps: np.ndarray | None = None, params=None, *, robot: str | None = None, joints_topic=None
) -> Trajectory:
    """Wheel odometry with the gyro's heading (``base_link`` in ``odom``), at ``stamps`` if given.

    Uses ``rec.joints(joints_topic)``, ``rec.imu_stream()`` and the robot profile
    ``robot`` (default: the one whose wheel joints the recording names, see
    :func:`lego_slam.io.robots.profile_for_recording`, which falls back on the recording's
    ``/robot_description`` URDF) for the joint names and the nominal
    :class:`~lego_slam.odometry.DiffDriveParams` (or ``params``); stamps outside
    the wheel readings take the first / last pose.

    Raises
    ------
    RecordingError
        No joint states, no IMU, or joints no robot profile knows (the message lists them).
    """
    joints = rec.joints(joints_topic)
    prof = profile_for_recording(rec, robot, joints_topic)
    wheels = WheelReadings.from_joints(joints, *prof.joints)
    gyro = GyroReadings(*imu_yaw(rec.imu_stream()))
    params = params or DiffDriveParams.from_mapping(prof.robot, source=str(prof.path))
    fused = fuse_heading(wheels, params, gyro).trajectory
    if stamps is None:
        return fused
    t = np.clip(np.asarray(stamps, dtype=float), fused.stamps[0], fused.stamps[-1])
    out = fused.interpolate(t)
    return Trajectory(
        np.asarray(stamps, dtype=float), out.positions, out.quaternions, "odom", "base_link",
        "wheel + gyro odometry",
    )  # fmt: skip


class _ScanView:
    """A view of a recording with only the scans ``index`` on one topic (odometry etc. kept)."""

    def __init__(self, rec, topic: str, index: np.ndarray) -> None:
        self._rec, self._topic = rec, topic
        s = rec.scan(topic)
        per_scan = {"stamps", "ranges", "intensities", "poses", "odom_poses"}
        cut = {k: getattr(s, k)[index] for k in per_scan if getattr(s, k, None) is not None}
        self._scans = replace(s, **cut)

    def scan(self, topic: str | None = None):
        return self._scans

    def __getattr__(self, name):
        return getattr(self._rec, name)


def slam_map(
    rec, run: SlamRun, *, topic: str | None = None, resolution: float = 0.05, progress: bool = False
):
    """The occupancy grid of the scans at the SLAM poses (de-skewed per beam), frame ``map``.

    The grid covers the trajectory plus the sensor's reach (at most 10 m); CARMEN
    logs use the SICK sensor model.  Returns the :class:`~lego_slam.grid.MapResult`.
    """
    scans, mount = robot_scans(rec, run.scans(rec, topic), run.config.base_frame)
    scans = remove_veiling(scans, run.config.veiling_angle)
    model = SensorModel.sick_lms() if rec.format == "carmen" else SensorModel()
    start, end = scan_poses(run.trajectory, scans, mount)
    reach = min(model.max_range or scans.range_max, scans.range_max, 10.0)
    spec = GridSpec.covering(start[:, :2], resolution, margin=reach, frame_id="map")
    config = MappingConfig(spec=spec, model=model)
    return build_map(scans, start, poses_end=end, config=config, progress=progress)
