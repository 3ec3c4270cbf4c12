"""Recordings through the driver chain have the bundled bags' layout and the simulator's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.core.errors import LegoSlamError
from lego_slam.ev3.record import Segment, parse_script, record_brick, record_sim
from lego_slam.ev3.sim_brick import SimBrick
from lego_slam.io import open_recording
from lego_slam.odometry import DiffDriveParams
from lego_slam.sim.params import RobotParams
from lego_slam.sim.robot import driver_odometry

SCRIPT = [Segment(1.2, 0.15, 0.0), Segment(1.0, 0.0, 0.8)]
CAMERA = {"/camera/camera/color/image_raw/compressed", "/camera/camera/color/camera_info"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("ev3") / "sim_bag"
    path, drive = record_sim(out, SCRIPT, seed=3)
    return path, drive, open_recording(path)


@pytest.mark.slow
def test_the_recording_has_the_layout_of_the_bundled_bags(recorded):
    _, _, rec = recorded
    bundled = open_recording(data.path("bags/room_loop"))
    types = {t.name: t.msgtype for t in rec.topics}
    assert types == {t.name: t.msgtype for t in bundled.topics if t.name not in CAMERA}
    assert rec.tf.frames() == bundled.tf.frames()
    np.testing.assert_allclose(rec.tf.lookup("base_link", "laser"), bundled.tf.lookup("base_link", "laser"))
    assert rec.joints().names == ["left_wheel_joint", "right_wheel_joint"]
    odom = rec.odom()
    assert (odom.frame_id, odom.child_frame_id) == ("odom", "base_link")
    assert rec.ground_truth is not None and rec.ground_truth.frame_id == "map"
    scans = rec.scan()
    assert 18 <= len(scans.stamps) <= 26 and np.isfinite(scans.ranges).mean() > 0.9


def test_odometry_in_the_bag_is_the_simulators_dead_reckoning_and_tracks_the_truth(recorded):
    path, drive, rec = recorded
    ticks = np.array([s.ticks for s in drive.states])
    nominal = DiffDriveParams.from_yaml(path / "truth.yaml")
    robot = RobotParams(wheel_radius=nominal.wheel_radius, track_width=nominal.track_width)
    ref, _ = driver_odometry(np.array([s.t_brick for s in drive.states]), ticks, robot)
    odom = rec.odom()
    np.testing.assert_allclose(odom.poses[:, :2], ref[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (odom.poses[:, 2] - ref[:, 2]))), 0.0, atol=1e-9)
    # /joint_states are the brick's counts in radians
    np.testing.assert_allclose(rec.joints().positions, ticks * np.pi / 180, atol=1e-12)
    # the truth in odom: same start, apart only by the wrong nominal geometry and the slip
    gt = rec.ground_truth
    T_map_odom = np.eye(4)
    T_map_odom[:2, 3] = [0.8, 0.8]
    gt_end = np.linalg.inv(T_map_odom) @ gt.matrices[-1]
    assert 0.12 < odom.poses[-1, 0] < 0.2 and 0.55 < odom.poses[-1, 2] < 0.85
    assert np.linalg.norm(odom.poses[-1, :2] - gt_end[:2, 3]) < 0.01
    true = DiffDriveParams.from_yaml(path / "truth.yaml", which="true")
    assert abs(true.track_width / nominal.track_width - 1.025) < 1e-9
    # the gyro yaw (from the brick, counter-clockwise) follows the true heading within its quantisation
    imu = rec.imu_stream()
    yaw_true = np.arctan2(gt_end[1, 0], gt_end[0, 0])
    q = imu.orientations[-1]
    assert imu.frame_id == "imu_link" and abs(2 * np.arctan2(q[2], q[3]) - yaw_true) < np.radians(2.5)


@pytest.mark.slow
def test_recording_from_a_brick_without_the_simulator_has_only_the_robots_own_topics(tmp_path):
    with SimBrick(seed=9) as brick:
        path, drive = record_brick(
            tmp_path / "brick_bag", "127.0.0.1", brick.port, [Segment(0.6, 0.1, 0.0)], token=brick.token
        )
    rec = open_recording(path)
    assert {t.name for t in rec.topics} == {"/joint_states", "/odom", "/imu", "/tf"}
    assert len(rec.odom().stamps) == len(drive.states) > 40


def test_scripts_with_errors_name_the_file_and_line(tmp_path):
    assert parse_script("# a comment\n0.5 0.1 0\n\n1 0 -0.5  # turn") == [
        Segment(0.5, 0.1, 0.0),
        Segment(1.0, 0.0, -0.5),
    ]
    with pytest.raises(LegoSlamError, match=r"s.txt:2: expected 'duration v w'"):
        parse_script("1 0 0\n1 fast 0\n", "s.txt")
    with pytest.raises(LegoSlamError, match=r"s.txt:1: duration must be positive"):
        parse_script("-1 0 0", "s.txt")
    with pytest.raises(LegoSlamError, match="no segments"):
        parse_script("# nothing\n", "s.txt")


def test_stamps_follow_each_connections_clock_after_a_brick_restart():
    """A restarted brick starts a new clock: every connection gets its own laptop - brick offset."""
    from lego_slam.ev3.client import BrickState
    from lego_slam.ev3.record import drive_script

    class FakeClient:
        host, port = "fake", 0
        geometry = {"wheel_radius": 0.028, "track_width": 0.125, "ticks_per_rev": 360}
        connections, link_drops, dropped_states = 2, 1, 0

        def __init__(self):
            # 1 s on a brick whose clock reads 500 s, then 1 s after a restart (clock near 3 s);
            # the laptop receives each frame 2-5 ms late
            delay = np.random.default_rng(0).uniform(0.002, 0.005, 100)
            self.pending = [
                BrickState(k, 500.0 + 0.02 * k, 1000.0 + 0.02 * k + delay[k], (k, k), (0.0, 0.0), 0, 0, 0, 1)
                for k in range(50)
            ] + [
                BrickState(
                    k, 3.0 + 0.02 * k, 1001.5 + 0.02 * k + delay[50 + k], (k, k), (0.0, 0.0), 0, 0, 0, 2
                )
                for k in range(50)
            ]

        def wait_connected(self, timeout):
            return True

        def set_twist(self, v, w):
            pass

        def states(self):
            out, self.pending = self.pending, []
            return out

    drive = drive_script(FakeClient(), [Segment(0.05, 0.0, 0.0)], settle=0.0)
    stamps = np.array([s.stamp for s in drive.samples])
    received = np.array([s.received for s in drive.states])
    assert np.all(np.diff(stamps) > 0)
    assert np.all((received - stamps >= 0) & (received - stamps < 0.0031))  # minus the smallest delay
    assert abs(drive.offset - (1001.5 - 3.0 + 0.002)) < 0.001
    # the pose continues across the restart (the counters are re-based): 49 + 49 ticks forward
    assert abs(drive.samples[-1].pose[0] - 98 * np.pi / 180 * 0.028) < 1e-12
