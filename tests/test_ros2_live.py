"""The live algorithms without ROS: one scan at a time equals the offline ``lego-slam icp`` bit for bit."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from ros2_support import require_ros

from lego_slam.core import data
from lego_slam.core.errors import LegoSlamError
from lego_slam.icp.odometry import LidarOdometry, LidarOdometryConfig, lidar_odometry, odom_at
from lego_slam.io import open_recording
from lego_slam.io.types import OdometryStream, ScanStream
from lego_slam.ros2.entry import node_defaults, parse_param
from lego_slam.ros2.live_icp import OdomBuffer
from lego_slam.ros2.params import odometry_config, odometry_defaults

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def room_loop():
    return open_recording(data.path("bags/room_loop"))


def _live(rec, scans, config, use_odom=True):
    """Feed scans and odometry in arrival order, as the node does."""
    odom = rec.odom()
    mount = rec.tf.lookup("base_link", scans.frame_id)
    live, buf, j, out = LidarOdometry(config, mount), OdomBuffer(), 0, []
    for k in range(len(scans)):
        t = scans.stamps[k]
        while use_odom and j < len(odom) and not buf.covers(t):
            buf.add(odom.stamps[j], odom.poses[j])
            j += 1
        out.append(live.add(scans.ranges[k], scans.angles, scans.range_min, scans.range_max,
                             buf.at(t) if use_odom else None).pose)  # fmt: skip
    return np.array(out), live


def _head(s: ScanStream, n: int) -> ScanStream:
    return ScanStream(s.stamps[:n], s.ranges[:n], s.angles, s.range_min, s.range_max, s.frame_id)


def test_incremental_equals_offline_scan2map(room_loop):
    sub = _head(room_loop.scan(), 400)  # 40 s: the first loop corner, ~20 keyframes
    mount = room_loop.tf.lookup("base_link", "laser")
    off = lidar_odometry(sub, odom_poses=odom_at(room_loop.odom(), sub.stamps), mount=mount)
    poses, live = _live(room_loop, sub, LidarOdometryConfig())
    assert poses.shape == off.poses.shape == (400, 3)
    np.testing.assert_array_equal(poses, off.poses)
    assert live.n_keyframes == off.n_keyframes and live.n_fallbacks == int(off.fallback.sum())


def test_incremental_equals_offline_scan2scan_constant_velocity(room_loop):
    sub = _head(room_loop.scan(), 120)
    cfg = LidarOdometryConfig(mode="scan2scan", prior="constant_velocity")
    off = lidar_odometry(sub, mount=room_loop.tf.lookup("base_link", "laser"), config=cfg)
    poses, _ = _live(room_loop, sub, cfg, use_odom=False)
    np.testing.assert_array_equal(poses, off.poses)
    assert np.ptp(poses[:, 0]) > 0.3  # the robot moved: the check compares real registrations


@pytest.mark.parametrize(
    "options",
    [
        {"multi_start": True},
        {"prior_sigma": (0.05, 0.02)},
        {"mode": "scan2scan", "prior_sigma": (0.05, 0.02)},
    ],
    ids=["multi_start", "prior_sigma", "scan2scan_prior_sigma"],
)
def test_incremental_equals_offline_with_options(room_loop, options):
    """Every option of the offline loop is mirrored (a change there that is not shows up here)."""
    from dataclasses import replace

    sub = _head(room_loop.scan(), 150)
    cfg = replace(LidarOdometryConfig(), **options)
    mount = room_loop.tf.lookup("base_link", "laser")
    off = lidar_odometry(sub, odom_poses=odom_at(room_loop.odom(), sub.stamps), mount=mount, config=cfg)
    poses, _ = _live(room_loop, sub, cfg)
    np.testing.assert_array_equal(poses, off.poses)


def test_odom_buffer_interpolates_like_odom_at(room_loop):
    odom = room_loop.odom()
    t = np.sort(np.random.default_rng(3).uniform(odom.stamps[0] - 1, odom.stamps[-1] + 1, 200))
    buf = OdomBuffer()
    for ts, p in zip(odom.stamps, odom.poses):
        buf.add(ts, p)
    got = np.array([buf.at(x) for x in t])
    np.testing.assert_array_equal(got, odom_at(odom, t))
    assert not buf.add(odom.stamps[0], odom.poses[0])  # an older sample is refused


def test_odom_buffer_unwraps_exactly_like_numpy_on_wild_yaw():
    """Steps of any size, including exactly ±π, and a buffer that halves itself when full."""
    rng = np.random.default_rng(5)
    n = 3000
    t = np.cumsum(rng.uniform(0.01, 0.03, n))
    yaw = np.angle(np.exp(1j * rng.normal(0.0, 1.5, n).cumsum()))
    yaw[100:103] = [0.0, np.pi, 0.0]  # ±π steps: numpy keeps the step's sign
    poses = np.column_stack([rng.normal(size=n).cumsum(), rng.normal(size=n).cumsum(), yaw])
    buf = OdomBuffer()
    for ts, p in zip(t, poses):
        buf.add(ts, p)
    q = rng.uniform(t[0] - 1, t[-1] + 1, 500)
    got = np.array([buf.at(x) for x in q])
    np.testing.assert_array_equal(got, odom_at(OdometryStream(t, poses, np.zeros((n, 3))), q))
    small = OdomBuffer(max_samples=1000)
    for ts, p in zip(t, poses):
        small.add(ts, p)
    assert len(small) <= 1000 and small.last_stamp == t[-1]
    late = q[q > t[-len(small)]]
    d = np.array([small.at(x) for x in late]) - np.array([buf.at(x) for x in late])
    assert np.abs(np.angle(np.exp(1j * d[:, 2]))).max() < 1e-9 and np.abs(d[:, :2]).max() == 0


def test_parameters_round_trip_and_validate():
    cfg = LidarOdometryConfig()
    assert odometry_config(odometry_defaults(cfg)) == cfg
    as_ros = {k: list(v) if isinstance(v, tuple) else v for k, v in odometry_defaults(cfg).items()}
    assert odometry_config(as_ros) == cfg  # array parameters come back as lists
    assert odometry_config({"max_distance": 0.2, "mode": "scan2scan"}).icp.max_distance == 0.2
    with pytest.raises(ValueError, match="mode"):
        odometry_config({"mode": "sideways"})
    defaults = node_defaults("icp")
    assert parse_param("voxel:=0", defaults) == ("voxel", 0.0)
    assert parse_param("laser_mount:=[0.1, 0, 0]", defaults) == ("laser_mount", [0.1, 0.0, 0.0])
    assert parse_param("prior_sigma:=[1, 0.02]", defaults) == ("prior_sigma", [1.0, 0.02])
    with pytest.raises(LegoSlamError, match="unknown parameter 'voxle'"):
        parse_param("voxle:=0.1", defaults)
    with pytest.raises(LegoSlamError, match="not a int"):
        parse_param("max_iterations:=many", defaults)


def test_cli_without_rclpy_says_how_to_install(tmp_path):
    """rclpy hidden (sys.modules entry None): `lego-slam ros icp` prints one line and exits 2."""
    code = "import sys; sys.modules['rclpy'] = None; from lego_slam.cli import main; sys.exit(main(['ros', 'icp']))"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install -e .[ros]" in lines[0] and "/opt/ros/jazzy" in lines[0]


def test_rosbags_messages_become_rclpy_messages():
    """ROS 1 objects (header with seq, images, nested arrays) → rclpy messages, field by field."""
    require_ros()
    from geometry_msgs.msg import PoseArray
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import CompressedImage, LaserScan

    from lego_slam.ros2.convert import from_rosbags

    ros1 = get_typestore(Stores.ROS1_NOETIC)
    Header, Time = ros1.types["std_msgs/msg/Header"], ros1.types["builtin_interfaces/msg/Time"]
    hdr = Header(seq=7, stamp=Time(sec=12, nanosec=345), frame_id="/laser")
    ranges = np.array([1.5, np.inf, 0.25], dtype=np.float32)
    scan = ros1.types["sensor_msgs/msg/LaserScan"](
        hdr, -1.0, 1.0, 0.5, 0.0, 0.1, 0.02, 5.6, ranges, np.zeros(0, np.float32)
    )
    m = from_rosbags(scan, LaserScan)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (12, 345, "/laser")
    np.testing.assert_array_equal(np.asarray(m.ranges, np.float32), ranges)
    assert m.angle_increment == 0.5 and m.range_max == pytest.approx(5.6)
    jpeg = ros1.types["sensor_msgs/msg/CompressedImage"](hdr, "jpeg", np.arange(10, dtype=np.uint8))
    assert bytes(from_rosbags(jpeg, CompressedImage).data) == bytes(range(10))
    P = {k: ros1.types[f"geometry_msgs/msg/{k}"] for k in ("Pose", "Point", "Quaternion", "PoseArray")}
    pa = P["PoseArray"](hdr, [P["Pose"](P["Point"](1.0, 2.0, 3.0), P["Quaternion"](0.0, 0.0, 0.6, 0.8))] * 2)
    back = from_rosbags(pa, PoseArray)
    assert len(back.poses) == 2 and back.poses[1].position.y == 2.0 and back.poses[0].orientation.w == 0.8


def test_domain_reservations_are_exclusive_and_skip_unopenable_lock_files(monkeypatch):
    import os

    from lego_slam.ros2 import runtime

    with runtime.DomainReservation(seed=7) as a, runtime.DomainReservation(seed=7) as b:
        assert a.domain_id != b.domain_id  # the second one finds the first id locked
    real_open = os.open

    def refuse(path, flags, *mode):  # another user's 0644 lock file, or protected_regular
        if str(path).endswith(f"-{a.domain_id}.lock"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, flags, *mode)

    monkeypatch.setattr(runtime.os, "open", refuse)
    with runtime.DomainReservation(seed=7) as c:
        assert c.domain_id not in (a.domain_id, None)
