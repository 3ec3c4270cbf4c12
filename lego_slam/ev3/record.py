"""Record a bag through the real driver chain: scripted commands → client → (simulated) brick → bag.

``lego-slam ev3 record --sim --out BAG`` starts a simulated brick on
127.0.0.1 (:class:`~lego_slam.ev3.sim_brick.SimBrick`, the kit's robot model
in the room world), drives it over the TCP protocol with the same
:class:`~lego_slam.ev3.client.EV3Client` and
:class:`~lego_slam.ev3.convert.StateConverter` as the ``lego_driver`` node,
and writes a ROS 2 bag with the layout of the bundled bags
(:mod:`lego_slam.sim.record`): ``/joint_states``, ``/odom``, ``/tf``
(``odom → base_link``), ``/imu``, ``/tf_static`` (the robot's mounts) and,
because the simulator knows the true motion, ``/scan`` (the Hokuyo along
the true path, as ``urg_node2`` would publish it) and ``/ground_truth``,
with ``truth.yaml`` beside the bag.  There is no camera stream (render one
with ``lego-slam simulate``).

With ``--host`` instead of ``--sim`` the same command records from the real
brick (no ``/scan``, ``/ground_truth``; record the lidar with ``ros2 bag
record`` next to ``lego_driver``, see ``docs/robot.md``).

Scripts: one segment per line, ``duration_s v_m_s w_rad_s``, ``#`` comments.
Stamps are the laptop's clock (the brick's time mapped by the converter).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ..core import data
from ..core import geometry as geo
from ..core.atomic import write_text
from ..core.errors import LegoSlamError, RecordingError
from ..io.writer import BagWriter
from ..sim.lidar import URG_TIME_INCREMENT, laser_height, simulate_scans
from ..sim.params import to_mapping
from ..sim.record import JOINT_NAMES, TOPICS, check_replaceable, static_transforms
from ..sim.robot import sensor_stamps
from ..sim.world import load_world
from .client import BrickState, EV3Client, Limits
from .convert import (
    IMU_ANGULAR_VELOCITY_COV,
    IMU_NO_ACCELERATION,
    IMU_ORIENTATION_COV,
    ODOM_POSE_COV,
    ODOM_TWIST_COV,
    Sample,
    StateConverter,
)
from .sim_brick import SimBrick

LOG = logging.getLogger("lego_slam.ev3.record")

#: a 0.5 m square driven with teleop speeds, turning on the spot at the corners
DEFAULT_SCRIPT = """\
# duration_s  v_m_s  w_rad_s
1.0  0.0   0.0
3.5  0.15  0.0
1.0  0.0   0.0
2.2  0.0   0.8
1.0  0.0   0.0
3.5  0.15  0.0
1.0  0.0   0.0
2.2  0.0   0.8
1.0  0.0   0.0
3.5  0.15  0.0
1.5  0.0   0.0
"""


@dataclass(frozen=True)
class Segment:
    """Hold the twist ``(v m/s, w rad/s)`` for ``duration`` seconds."""

    duration: float
    v: float
    w: float


def parse_script(text: str, source: str = "<script>") -> list[Segment]:
    """Segments from ``duration v w`` lines.

    Raises
    ------
    LegoSlamError
        Naming ``source`` and the line.

    Examples
    --------
    >>> parse_script("2 0.1 0  # forward\\n1 0 0.5")
    [Segment(duration=2.0, v=0.1, w=0.0), Segment(duration=1.0, v=0.0, w=0.5)]
    """
    out = []
    for no, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        try:
            d, v, w = (float(p) for p in parts)
        except ValueError:
            raise LegoSlamError(
                f"{source}:{no}: expected 'duration v w' (three numbers), got {line!r}"
            ) from None
        if not (d > 0 and np.isfinite([d, v, w]).all()):
            raise LegoSlamError(
                f"{source}:{no}: duration must be positive and all values finite, got {line!r}"
            )
        out.append(Segment(d, v, w))
    if not out:
        raise LegoSlamError(f"{source}: no segments (lines of 'duration v w')")
    return out


@dataclass
class Drive:
    """What a scripted drive produced (laptop side).

    Attributes
    ----------
    states : list of BrickState
    samples : list of Sample
        Converted, stamps on the laptop clock.
    offset : float
        ``laptop − brick`` clock offset of the last connection, seconds.
    client : dict
        Link statistics (connections, link drops, dropped states).
    """

    states: list[BrickState] = field(default_factory=list)
    samples: list[Sample] = field(default_factory=list)
    offset: float = 0.0
    client: dict = field(default_factory=dict)


def drive_script(
    client: EV3Client, segments: list[Segment], *, settle: float = 0.5, timeout: float = 5.0
) -> Drive:
    """Run ``segments`` through a started ``client``; collect and convert every STATE."""
    if not client.wait_connected(timeout):
        raise RecordingError(
            f"no connection to the brick at {client.host}:{client.port} within {timeout:.0f} s"
        )
    conv = StateConverter(client.geometry)
    out = Drive()

    def pump(until: float, v: float = 0.0, w: float = 0.0) -> None:
        while True:
            client.set_twist(v, w)  # held like a key: feeds the client's command watchdog
            for s in client.states():
                out.states.append(s)
                out.samples.append(conv.update(s))
            if time.monotonic() >= until:
                return
            time.sleep(0.01)

    for seg in segments:
        pump(time.monotonic() + seg.duration, seg.v, seg.w)
    pump(time.monotonic() + settle)
    # one clock mapping per connection (a restarted brick has a new clock): the least-delayed frame's
    # offset, applied afterwards to every frame of that connection; stamps kept strictly increasing
    offsets: dict[int, float] = {}
    for st in out.states:
        offsets[st.connection] = min(offsets.get(st.connection, np.inf), st.received - st.t_brick)
    last = -np.inf
    for i, st in enumerate(out.states):
        last = max(st.t_brick + offsets[st.connection], last + 1e-6)
        out.samples[i] = dataclasses.replace(out.samples[i], stamp=float(last))
    out.offset = offsets[out.states[-1].connection] if out.states else 0.0
    out.client = {
        "connections": client.connections,
        "link_drops": client.link_drops,
        "dropped_states": client.dropped_states,
    }
    if client.link_drops:
        LOG.warning("the link dropped %d time(s) during the recording", client.link_drops)
    return out


def record_sim(
    out: str | os.PathLike[str],
    segments: list[Segment] | None = None,
    *,
    world=None,
    seed: int = 0,
    storage: str = "mcap",
    scans: bool = True,
    limits: Limits | None = None,
    command: str = "",
) -> tuple[Path, Drive]:
    """Drive a simulated brick with ``segments`` and write the bag folder ``out`` (+ ``truth.yaml``)."""
    check_replaceable(out, ("metadata.yaml",))
    world = world or load_world(data.path("worlds/room.yaml"))
    segments = segments or parse_script(DEFAULT_SCRIPT, "DEFAULT_SCRIPT")
    robot = world.robot
    limits = limits or Limits(robot.max_speed, robot.max_turn_rate, robot.accel, robot.turn_accel)
    brick = SimBrick(robot, seed=seed, start=world.start).start()
    try:
        client = EV3Client("127.0.0.1", brick.port, limits=limits, token=brick.token).start()
        try:
            drive = drive_script(client, segments)
        finally:
            client.stop()
    finally:
        brick.stop()
    truth = brick.hardware.drive_log()
    origin = brick.hardware.t0 + drive.offset  # bag time of truth.t == 0
    out = write_recording(
        out, drive, world=world, truth=truth, truth_origin=origin, seed=seed, storage=storage, scans=scans
    )
    dist = truth.path_length()
    odom_end = drive.samples[-1].pose
    gt_end = geo.compose(geo.inverse(np.asarray(world.start, dtype=float)), truth.poses[-1])
    doc = {
        "source": "lego-slam ev3 record --sim (driver chain through the simulated EV3 brick)",
        "command": command,
        "seed": seed,
        "script": [[s.duration, s.v, s.w] for s in segments],
        "bag_start": float(drive.samples[0].stamp),
        "duration": round(float(drive.samples[-1].stamp - drive.samples[0].stamp), 3),
        "path_length": round(dist, 4),
        "start_pose_map": [float(v) for v in world.start],
        "T_map_odom": np.round(geo.transform_from_se2(np.asarray(world.start, dtype=float)), 9).tolist(),
        "true": {
            "wheel_radius_left": robot.true_wheel_radius_left,
            "wheel_radius_right": robot.true_wheel_radius_right,
            "track_width": robot.true_track_width,
            "ticks_per_rev": robot.ticks_per_rev,
            "slip_std": robot.slip_std,
            "gyro_scale_error": robot.gyro.scale_error,
            "laser_mount": list(world.lidar.mount),
            "imu_mount": list(robot.gyro_mount),
        },
        "nominal": {
            "wheel_radius": robot.wheel_radius,
            "track_width": robot.track_width,
            "ticks_per_rev": robot.ticks_per_rev,
        },
        "robot": to_mapping(robot),
        "lidar": to_mapping(world.lidar),
        "link": drive.client | {"states": len(drive.states)},
        "summary": {
            "odometry_final_position_error_m": round(float(np.linalg.norm(odom_end[:2] - gt_end[:2])), 4),
            "odometry_final_yaw_error_deg": round(
                float(np.degrees(geo.wrap_angle(odom_end[2] - gt_end[2]))), 3
            ),
        },
    }
    write_text(out / "truth.yaml", yaml.safe_dump(doc, sort_keys=False))
    return out, drive


def record_brick(
    out: str | os.PathLike[str],
    host: str,
    port: int,
    segments: list[Segment],
    *,
    storage: str = "mcap",
    **client_kw,
) -> tuple[Path, Drive]:
    """Drive the brick at ``host:port`` with ``segments`` and write its streams (no scans, no truth).

    ``client_kw`` go to :class:`~lego_slam.ev3.client.EV3Client`: ``limits``, ``token`` (None:
    the token file, :func:`~lego_slam.ev3.client.load_token`), ...
    """
    check_replaceable(out, ("metadata.yaml",))
    client = EV3Client(host, port, **client_kw).start()
    try:
        drive = drive_script(client, segments)
    finally:
        client.stop()
    return write_recording(out, drive, storage=storage), drive


def write_recording(
    out: str | os.PathLike[str],
    drive: Drive,
    *,
    world=None,
    truth=None,
    truth_origin: float = 0.0,
    seed: int = 0,
    storage: str = "mcap",
    scans: bool = True,
) -> Path:
    """Write the converted STATE stream (and, with the true motion, scans and ground truth) as a bag.

    Parameters
    ----------
    drive : Drive
    world : World or None
        Mounts for ``/tf_static``; with ``truth`` also the walls for ``/scan``.
    truth : DriveLog or None
        True motion of the simulated robot, ``truth.t`` seconds after ``truth_origin`` (bag clock).
    """
    if not drive.samples:
        raise RecordingError(f"{Path(out).name}: no STATE frames were received; nothing to record")
    events: list[tuple[float, int, str, int]] = [
        (s.stamp, 1, "state", i) for i, s in enumerate(drive.samples)
    ]
    scan_stamps = gt_stamps = np.zeros(0)
    scan_ranges = None
    rng = np.random.default_rng(seed)
    t0, t1 = drive.samples[0].stamp, drive.samples[-1].stamp
    if truth is not None and world is not None:
        gt_stamps = np.arange(t0, t1, 0.02)
        gt_poses = truth.pose_at(gt_stamps - truth_origin)
        if scans:
            lidar = world.lidar
            scan_stamps = sensor_stamps(
                t0, t1 - lidar.scan_time, lidar.rate_hz, world.robot.stamp_jitter, rng
            )
            segs = world.segments(min_height=laser_height(lidar, world.robot.base_height))
            scan_ranges = simulate_scans(truth, scan_stamps, lidar, segs, rng, t_offset=truth_origin)
        events += [(float(s), 1, "gt", i) for i, s in enumerate(gt_stamps)]
        events += [(float(s), 1, "scan", i) for i, s in enumerate(scan_stamps)]
    events.sort()
    out = Path(out)
    with BagWriter(out, storage=storage) as w:
        if world is not None:
            w.tf(t0, static_transforms(world), static=True)
        for stamp, _, kind, i in events:
            if kind == "state":
                s = drive.samples[i]
                w.joint_states(TOPICS["joints"], stamp, JOINT_NAMES, s.joint_positions, s.joint_velocities)
                w.odometry(
                    TOPICS["odom"], stamp, s.pose, s.velocity,
                    pose_covariance=ODOM_POSE_COV, twist_covariance=ODOM_TWIST_COV,
                )  # fmt: skip
                w.tf(stamp, [("odom", "base_link", geo.transform_from_se2(s.pose))])
                w.imu(
                    TOPICS["imu"], stamp, orientation=geo.quat_from_yaw(s.gyro_yaw),
                    angular_velocity=[0.0, 0.0, s.gyro_rate], linear_acceleration=[0.0, 0.0, 0.0],
                    frame_id="imu_link", orientation_covariance=IMU_ORIENTATION_COV,
                    angular_velocity_covariance=IMU_ANGULAR_VELOCITY_COV,
                    linear_acceleration_covariance=IMU_NO_ACCELERATION,
                )  # fmt: skip
            elif kind == "gt":
                T = geo.transform_from_se2(gt_poses[i], z=world.robot.base_height)
                w.pose_stamped(TOPICS["ground_truth"], stamp, T, frame_id="map")
            else:
                lidar = world.lidar
                w.scan(
                    TOPICS["scan"], stamp, scan_ranges[i], angle_min=lidar.angle_min,
                    angle_increment=lidar.angle_increment, range_min=lidar.range_min,
                    range_max=lidar.range_max, frame_id=lidar.frame_id,
                    time_increment=URG_TIME_INCREMENT, scan_time=lidar.scan_time,
                )  # fmt: skip
    return out
