"""Run a scenario: the true motion and every sensor stream, on the bag clock (nothing is written).

Determinism: every random process draws from its own child of
``numpy.random.SeedSequence(seed)`` (drive, teleop pauses, stamps, lidar,
gyro, camera noise, exposure), so the same seed gives the same data, a
different seed different noise everywhere, and leaving the camera out does
not change the other sensors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import geometry as geo
from .lidar import laser_height, simulate_scans
from .robot import DriveLog, driver_odometry, encoder_ticks, sensor_stamps, simulate_drive, simulate_gyro
from .scenarios import Scenario, make_scenario
from .teleop import TeleopConfig, TeleopDriver
from .world import World

#: bag clock at the start of every simulated recording (2025-06-16 12:00 UTC, day 1 of the report)
BAG_START = 1750075200.0

GROUND_TRUTH_RATE = 50.0
_STREAMS = ("drive", "teleop", "stamps", "lidar", "gyro", "camera", "exposure")


@dataclass
class Simulation:
    """Everything a scenario produced, on the bag clock (seconds).

    Attributes
    ----------
    world, scenario, seed
    drive : DriveLog
        True motion (times from 0; bag time = ``t0 + drive.t``).
    t0 : float
        Bag time of the start of the drive.
    scan_stamps, scans : (N,), (N, B) float32
    joint_stamps, joint_positions, joint_velocities : (J,), (J, 2), (J, 2)
        Radians, rad/s (whole encoder degrees; speed over the last reading).
    odom_stamps, odom_poses, odom_velocities : (K,), (K, 3), (K, 3)
        Driver odometry, ``base_link`` in ``odom``.
    imu_stamps, gyro_rate, gyro_angle, gyro_bias : (G,) each
    gt_stamps, gt_poses : (T,), (T, 3)
        Ground truth, ``base_link`` in ``map``.
    image_stamps : (F,)
    images : list of bytes
        JPEG frames (empty when simulated with ``camera=False``).
    exposures : (F,)
    """

    world: World
    scenario: Scenario
    seed: int
    drive: DriveLog
    t0: float
    scan_stamps: np.ndarray
    scans: np.ndarray
    joint_stamps: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    odom_stamps: np.ndarray
    odom_poses: np.ndarray
    odom_velocities: np.ndarray
    imu_stamps: np.ndarray
    gyro_rate: np.ndarray
    gyro_angle: np.ndarray
    gyro_bias: np.ndarray
    gt_stamps: np.ndarray
    gt_poses: np.ndarray
    image_stamps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    images: list = field(default_factory=list)
    exposures: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def T_map_odom(self) -> np.ndarray:
        """``(4, 4)``: ``odom`` is where the robot started."""
        return geo.transform_from_se2(self.scenario.start)


def simulate(
    world: World,
    scenario: str,
    seed: int,
    *,
    camera: bool = True,
    camera_fps: float | None = None,
    progress: bool = False,
) -> Simulation:
    """Run ``scenario`` in ``world`` and produce every sensor stream (nothing is written).

    Parameters
    ----------
    world : World
    scenario : str
        ``"loop"``, ``"spin"`` or ``"short"`` (:mod:`lego_slam.sim.scenarios`).
    seed : int
        Seeds every random process.
    camera : bool
        Render and JPEG-encode the colour frames (the slow part).
    camera_fps : float or None
        Override the scenario's frame rate.
    progress : bool
        Show a tqdm bar while rendering.
    """
    rngs = dict(
        zip(_STREAMS, (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(_STREAMS))))
    )
    sc = make_scenario(world, scenario, rngs["teleop"], camera_fps=camera_fps)
    robot = world.robot
    teleop = TeleopDriver(sc.plan, TeleopConfig.from_robot(robot))
    drive = simulate_drive(robot, teleop, sc.start, rngs["drive"])
    t0 = BAG_START
    t1 = t0 + drive.duration
    rs = rngs["stamps"]
    jit = robot.stamp_jitter

    scan_stamps = sensor_stamps(t0, t1 - 0.1, world.lidar.rate_hz, jit, rs)
    segs = world.segments(min_height=laser_height(world.lidar, robot.base_height))
    scans = simulate_scans(drive, scan_stamps, world.lidar, segs, rngs["lidar"], t_offset=t0)

    joint_stamps = sensor_stamps(t0, t1, robot.joint_rate_hz, jit, rs)
    ticks = encoder_ticks(drive, joint_stamps - t0, robot.ticks_per_rev)
    tick_rad = 2 * np.pi / robot.ticks_per_rev
    joint_pos = ticks * tick_rad
    joint_vel = np.zeros_like(joint_pos)
    joint_vel[1:] = np.diff(joint_pos, axis=0) / np.diff(joint_stamps)[:, None]

    odom_stamps = sensor_stamps(t0, t1, robot.odom_rate_hz, jit, rs)
    odom_ticks = encoder_ticks(drive, odom_stamps - t0, robot.ticks_per_rev)
    odom_poses, odom_vel = driver_odometry(odom_stamps, odom_ticks, robot)

    imu_stamps = sensor_stamps(t0, t1, robot.gyro.rate_hz, jit, rs)
    gyro = simulate_gyro(drive, imu_stamps - t0, robot.gyro, rngs["gyro"])

    gt_stamps = sensor_stamps(t0, t1, GROUND_TRUTH_RATE, 0.0, rs, offset=0.0)
    gt_poses = drive.pose_at(gt_stamps - t0)

    sim = Simulation(
        world, sc, int(seed), drive, t0, scan_stamps, scans, joint_stamps, joint_pos, joint_vel,
        odom_stamps, odom_poses, odom_vel, imu_stamps, gyro.rate, gyro.angle, gyro.bias, gt_stamps, gt_poses,
    )  # fmt: skip
    if camera:
        _render(sim, rngs["camera"], rngs["exposure"], rs, progress=progress)
    return sim


def _render(
    sim: Simulation, rng: np.random.Generator, rng_exp: np.random.Generator, rs, *, progress: bool
) -> None:
    from .camera import encode_jpeg, motion_blur, render_frame  # cv2: slow to import

    cam = sim.world.camera
    fps = sim.scenario.camera_fps
    stamps = sensor_stamps(sim.t0, sim.t0 + sim.drive.duration, fps, sim.world.robot.stamp_jitter, rs)
    # auto-exposure wandering around 1 (Ornstein-Uhlenbeck, tau 3 s, std 0.15)
    a = np.exp(-1.0 / (fps * 3.0))
    e = np.zeros(len(stamps))
    steps = rng_exp.normal(0.0, 0.15 * np.sqrt(1 - a * a), len(stamps))
    for k in range(1, len(stamps)):
        e[k] = a * e[k - 1] + steps[k]
    exposures = np.clip(1.0 + e, 0.55, 1.5)
    T_base_opt = cam.T_base_optical()
    poses = sim.drive.pose_at(stamps - sim.t0)
    dt = 0.01
    ahead = sim.drive.pose_at(stamps - sim.t0 + dt)
    iterator = range(len(stamps))
    if progress:
        from tqdm.auto import tqdm  # tqdm: progress bars only

        iterator = tqdm(iterator, desc=f"rendering {sim.scenario.name}", unit="frame")
    images = []
    R_opt_base = T_base_opt[:3, :3].T
    for k in iterator:
        T_map_base = geo.transform_from_se2(poses[k], z=sim.world.robot.base_height)
        wz = float(geo.wrap_angle(ahead[k, 2] - poses[k, 2])) / dt
        v = float(np.linalg.norm(ahead[k, :2] - poses[k, :2])) / dt
        blur = motion_blur(cam, R_opt_base @ np.array([0.0, 0.0, wz]), R_opt_base @ np.array([v, 0.0, 0.0]))
        img = render_frame(
            sim.world, T_map_base @ T_base_opt, cam, rng, exposure=float(exposures[k]), blur=blur
        )
        images.append(encode_jpeg(img, sim.scenario.jpeg_quality))
    sim.image_stamps, sim.images, sim.exposures = stamps, images, exposures


def odometry_error(sim: Simulation) -> tuple[float, float]:
    """Final driver-odometry error: position (m) and yaw (deg) against the truth in ``odom``."""
    gt = geo.compose(geo.inverse(sim.scenario.start), sim.drive.pose_at(sim.odom_stamps[-1:] - sim.t0))[0]
    od = sim.odom_poses[-1]
    return float(np.linalg.norm(od[:2] - gt[:2])), float(np.degrees(geo.wrap_angle(od[2] - gt[2])))


def gyro_error(sim: Simulation) -> float:
    """Final gyro yaw error, degrees."""
    yaw = np.interp(sim.imu_stamps[-1] - sim.t0, sim.drive.t, sim.drive.poses[:, 2]) - sim.scenario.start[2]
    return float(np.degrees(geo.wrap_angle(sim.gyro_angle[-1] - yaw)))
