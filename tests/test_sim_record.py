"""Recording a scenario: topics, types and frames of the real robot; determinism; the two CLIs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import ROBOT_BAG_TYPES

from lego_slam.cli import main
from lego_slam.core import data
from lego_slam.core import geometry as geo
from lego_slam.sim.record import TOPICS, record, simulate, write_bag
from lego_slam.sim.world import load_world


@pytest.fixture(scope="module")
def world():
    return load_world(data.path("worlds/room.yaml"))


@pytest.fixture(scope="module")
def short_bag(world, tmp_path_factory):
    out = tmp_path_factory.mktemp("bags") / "short"
    sim = record(world, "short", 7, out, camera_fps=2.0)
    return sim, out


def raw_messages(path: Path) -> dict[str, list[bytes]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list[bytes]] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


@pytest.mark.slow
def test_plain_rosbags_sees_the_real_robots_topics_and_types(short_bag):
    from rosbags.highlevel import AnyReader

    sim, path = short_bag
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == ROBOT_BAG_TYPES
        frames = {}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in ("/tf", "/tf_static"):
                for tr in msg.transforms:
                    frames[(tr.header.frame_id, tr.child_frame_id)] = conn.topic
            elif conn.topic == "/scan":
                assert msg.header.frame_id == "laser" and len(msg.ranges) == 681
            elif conn.topic == "/joint_states":
                assert list(msg.name) == ["left_wheel_joint", "right_wheel_joint"]
            elif conn.topic == "/odom":
                assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
            elif conn.topic == "/ground_truth":
                assert msg.header.frame_id == "map"
            elif conn.topic.startswith("/camera"):
                assert msg.header.frame_id == "camera_color_optical_frame"
    assert frames == {
        ("odom", "base_link"): "/tf",
        ("base_link", "laser"): "/tf_static",
        ("base_link", "imu_link"): "/tf_static",
        ("base_link", "camera_link"): "/tf_static",
        ("camera_link", "camera_color_optical_frame"): "/tf_static",
    }


def test_kit_reader_sees_rates_frames_and_ground_truth(short_bag, world):
    from lego_slam.io import open_recording

    sim, path = short_bag
    rec = open_recording(path)
    rates = {
        "/scan": (rec.scan().stamps, 10.0),
        "/odom": (rec.odom().stamps, 30.0),
        "/joint_states": (rec.joints().stamps, 40.0),
        "/imu": (rec.imu_stream().stamps, 50.0),
        "/camera": (rec.image().stamps, 2.0),
    }
    for topic, (stamps, hz) in rates.items():
        d = np.diff(stamps)
        assert np.median(d) == pytest.approx(1.0 / hz, rel=0.05), topic
        assert np.all(d > 0) and d.std() > 1e-4, topic  # own clock, a little jitter
    # static mounts as in the robot file, camera optical frame = z forward
    T = rec.tf.lookup("base_link", "laser")
    np.testing.assert_allclose(T[:3, 3], world.lidar.mount[:3], atol=1e-9)
    T = rec.tf.lookup("base_link", "camera_color_optical_frame")
    np.testing.assert_allclose(T[:3, 2], [np.cos(0.035), 0, np.sin(0.035)], atol=1e-6)
    # ground truth = the simulated motion; odometry starts at the odom origin
    gt = rec.ground_truth
    np.testing.assert_allclose(gt.se2[:, :2], sim.gt_poses[:, :2], atol=1e-6)
    assert np.allclose(rec.odom().poses[0], 0.0, atol=1e-9)
    cam = rec.camera()
    np.testing.assert_allclose(cam.K, world.camera.K)
    assert (cam.width, cam.height) == (640, 480)
    truth = yaml.safe_load((path / "truth.yaml").read_text())
    assert truth["seed"] == 7 and truth["scenario"] == "short"
    assert truth["true"]["track_width"] == pytest.approx(world.robot.true_track_width)
    assert truth["nominal"]["wheel_radius"] == world.robot.wheel_radius


@pytest.mark.slow
def test_same_seed_same_messages_different_seed_different_noise(world, tmp_path):
    a = write_bag(simulate(world, "short", 11, camera_fps=1.0), tmp_path / "a")
    b = write_bag(simulate(world, "short", 11, camera_fps=1.0), tmp_path / "b")
    c = write_bag(simulate(world, "short", 12, camera=False), tmp_path / "c")
    ma, mb, mc = raw_messages(a), raw_messages(b), raw_messages(c)
    assert ma == mb
    assert len(ma[TOPICS["image"]]) >= 8
    for topic in ("/scan", "/imu", "/ground_truth", "/joint_states"):
        assert ma[topic] != mc[topic]
    assert TOPICS["image"] not in mc  # camera=False leaves the camera out


@pytest.mark.slow
def test_simulate_and_groundtruth_cli(tmp_path, capsys):
    from lego_slam.core.trajectory import read_tum

    out = tmp_path / "bag"
    assert (
        main(["simulate", "--scenario", "short", "--seed", "5", "--no-camera", "--quiet", "--out", str(out)])
        == 0
    )
    truth = yaml.safe_load((out / "truth.yaml").read_text())
    assert truth["seed"] == 5 and truth["summary"]["frames"] == 0
    assert truth["command"] == f"lego-slam simulate --scenario short --seed 5 --out {out} --no-camera"
    tum = tmp_path / "gt.tum"
    assert main(["groundtruth", str(out), "--out", str(tum)]) == 0
    gt = read_tum(tum)
    assert len(gt) > 300 and gt.path_length == pytest.approx(0.5, abs=0.03)
    assert np.allclose(gt.positions[0, :2], [0.8, 0.8])
    assert np.isclose(geo.yaw_from_quat(gt.quaternions[-1]), np.pi / 2, atol=np.radians(4))


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("walls: 3\n")
    assert main(["simulate", "--world", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.yaml" in err and "walls" in err
    assert main(["simulate", "--scenario", "dance", "--out", str(tmp_path / "x")]) == 2
    assert "unknown scenario 'dance'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    # never replace a folder that is not an earlier output
    precious = tmp_path / "thesis"
    precious.mkdir()
    (precious / "chapter1.tex").write_text("...")
    for scenario in ("short", "calibration"):
        assert main(["simulate", "--scenario", scenario, "--no-camera", "--out", str(precious)]) == 2
        assert "not an earlier output" in capsys.readouterr().err
    assert (precious / "chapter1.tex").read_text() == "..."
    # a recording without /ground_truth
    from lego_slam.io.writer import BagWriter

    with BagWriter(tmp_path / "scan_only") as w:
        w.scan("/scan", 1.0, np.ones(3), angle_min=0.0, angle_increment=0.1, range_min=0.02, range_max=5.6)
    assert main(["groundtruth", str(tmp_path / "scan_only"), "--out", str(tmp_path / "gt.tum")]) == 2
    assert "no /ground_truth" in capsys.readouterr().err
    assert not (tmp_path / "gt.tum").exists()
