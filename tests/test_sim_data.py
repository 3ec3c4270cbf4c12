"""The bundled recordings in data/bags: plain-rosbags readable, realistic drift, detectable markers, size."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from helpers import ROBOT_BAG_TYPES

from lego_slam.core import data
from lego_slam.core import geometry as geo
from lego_slam.sim.world import load_world

BAGS = ("room_loop", "room_spin")


@pytest.fixture(scope="module")
def world():
    return load_world(data.path("worlds/room.yaml"))


@pytest.mark.parametrize("name", BAGS)
def test_bundled_bag_opens_in_plain_rosbags(name):
    from rosbags.highlevel import AnyReader

    path = data.path(f"bags/{name}")
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == ROBOT_BAG_TYPES
        counts = {c.topic: c.msgcount for c in reader.connections}
        duration = (reader.end_time - reader.start_time) * 1e-9
    truth = yaml.safe_load((path / "truth.yaml").read_text())
    assert truth["duration"] == pytest.approx(duration, abs=0.2)
    assert counts["/scan"] == pytest.approx(10 * duration, rel=0.03)
    assert counts["/tf_static"] == 1
    assert counts["/camera/camera/color/camera_info"] == counts["/camera/camera/color/image_raw/compressed"]
    assert truth["command"].startswith("lego-slam simulate") and f"--seed {truth['seed']}" in truth["command"]
    # true geometry differs from nominal the way a worn LEGO robot's does
    t, n = truth["true"], truth["nominal"]
    assert 0.005 < abs(t["wheel_radius_left"] / n["wheel_radius"] - 1) < 0.015
    assert 0.02 <= abs(t["track_width"] / n["track_width"] - 1) <= 0.03


@pytest.mark.slow
def test_room_loop_is_a_drive_around_the_room_with_realistic_drift():
    from lego_slam.io import open_recording

    rec = open_recording(data.path("bags/room_loop"))
    assert 90 <= rec.duration <= 180
    gt = rec.ground_truth
    assert gt.path_length > 10
    np.testing.assert_allclose(gt.positions[-1, :2], gt.positions[0, :2], atol=0.15)  # loop closes
    odom = rec.odom()
    start = gt.se2[0]
    truth = geo.compose(geo.inverse(start), gt.interpolate(odom.stamps).se2)
    drift = np.linalg.norm(odom.poses[-1, :2] - truth[-1, :2]) / gt.path_length
    assert 0.01 < drift < 0.08  # a few percent of the distance travelled
    imu = rec.imu_stream()
    gyro_yaw = np.unwrap(geo.yaw_from_quat(imu.orientations))
    true_yaw = np.unwrap(gt.interpolate(imu.stamps).se2[:, 2]) - start[2]
    odom_err = np.abs(np.unwrap(odom.poses[:, 2]) - np.unwrap(truth[:, 2])).max()
    assert np.abs(gyro_yaw - true_yaw).max() < odom_err / 3
    # the EV3 gyro's 1 deg/s rate quantisation
    rate_deg = np.degrees(imu.angular_velocity[:, 2])
    assert np.allclose(rate_deg, np.round(rate_deg), atol=1e-6)


@pytest.mark.slow
def test_room_spin_markers_mostly_detected_not_always(world):
    import cv2

    from lego_slam.io import open_recording
    from lego_slam.sim.visibility import visible_markers

    rec = open_recording(data.path("bags/room_spin"))
    gt = rec.ground_truth
    turned = np.degrees(np.unwrap(gt.se2[:, 2])[-1] - gt.se2[0, 2])
    assert 360 < turned < 400
    images = rec.image()
    assert len(images) / rec.duration == pytest.approx(15, rel=0.05)
    T_base_opt = rec.tf.lookup("base_link", "camera_color_optical_frame")
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_100))
    recalls, wrong = [], 0
    for stamp, frame in images.frames(range(0, len(images), 4)):
        T = gt.interpolate(np.array([stamp])).matrices[0] @ T_base_opt
        seen = {v.id for v in visible_markers(world, T, world.camera)}
        _, ids, _ = detector.detectMarkers(frame)
        found = set() if ids is None else set(ids.ravel().tolist())
        wrong += len(found - seen)
        if seen:
            recalls.append(len(found & seen) / len(seen))
    recalls = np.array(recalls)
    assert len(recalls) > 60 and wrong <= 2
    assert np.mean(recalls >= 0.5) > 0.8  # most markers in most frames ...
    assert 0.5 < recalls.mean() < 0.95 and np.mean(recalls == 1.0) < 0.5  # ... but not all


def test_bundled_data_stays_under_40_mb():
    root = data.path("")
    total = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    assert total < 40e6


def _fields(msg) -> list:
    """A message flattened to its leaf values, in field order (numbers, strings, arrays)."""
    if hasattr(msg, "__dataclass_fields__"):
        return [v for name in msg.__dataclass_fields__ for v in _fields(getattr(msg, name))]
    if isinstance(msg, (list, tuple)):
        return [v for item in msg for v in _fields(item)]
    return [msg]


def _same_values(a: list, b: list, atol: float) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if isinstance(x, (float, np.floating, np.ndarray)) or isinstance(y, (float, np.floating, np.ndarray)):
            x, y = np.asarray(x), np.asarray(y)
            if x.shape != y.shape or not np.allclose(x, y, rtol=0.0, atol=atol, equal_nan=True):
                return False
        elif x != y:
            return False
    return True


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_spin"])
def test_bundled_bag_is_what_its_command_makes(world, tmp_path, name):
    """Same seed -> same messages: the bundled bag is reproducible by the current code.

    Integers, strings, stamps and sensor readings must be equal; poses computed
    with ``sin``/``cos`` may differ in the last bit between CPUs (numpy's SIMD
    paths for AVX2 and AVX-512 round differently), so floats are compared to
    1e-12. The camera is left out for speed; it draws from its own random streams.
    """
    from rosbags.highlevel import AnyReader  # slow to import

    from lego_slam.sim.record import simulate, write_bag

    path = data.path(f"bags/{name}")
    truth = yaml.safe_load((path / "truth.yaml").read_text())
    fresh = write_bag(simulate(world, truth["scenario"], truth["seed"], camera=False), tmp_path / name)

    def messages(p):
        out = {}
        with AnyReader([p]) as reader:
            for conn, t, raw in reader.messages():
                if not conn.topic.startswith("/camera"):
                    out.setdefault(conn.topic, []).append((t, _fields(reader.deserialize(raw, conn.msgtype))))
        return out

    got, want = messages(fresh), messages(path)
    assert sorted(got) == sorted(want)
    for topic in want:
        assert [t for t, _ in got[topic]] == [t for t, _ in want[topic]], topic
        differ = [
            k
            for k, ((_, a), (_, b)) in enumerate(zip(got[topic], want[topic]))
            if not _same_values(a, b, 1e-12)
        ]
        assert differ == [], f"{topic}: {len(differ)} messages differ, first at {differ[:1]}"
    # the comparison can fail: a pose off by a micrometre is caught
    assert not _same_values([1.0], [1.0 + 1e-6], 1e-12)
