"""``lego-slam info``: what it prints for a bag and a log, and one line + exit 2 on bad input."""

from __future__ import annotations

import numpy as np

from lego_slam.cli import main
from lego_slam.core import geometry as geo
from lego_slam.io import CameraInfo
from lego_slam.io.writer import BagWriter


def _bag(path):
    K = np.array([[600.0, 0, 320], [0, 601.0, 240], [0, 0, 1]])
    with BagWriter(path) as w:
        w.tf(50.0, [("base_link", "laser", geo.transform_from_se2([0.1, 0, 0]))], static=True)
        for i in range(21):
            t = 50.0 + 0.1 * i
            w.scan(
                "/scan",
                t,
                np.full(361, 2.0),
                angle_min=-np.pi / 2,
                angle_increment=np.pi / 360,
                range_min=0.05,
                range_max=8.0,
            )
            w.tf(t, [("odom", "base_link", geo.transform_from_se2([0.1 * i, 0, 0]))])
            w.pose_stamped("/ground_truth", t, geo.transform_from_se2([0.1 * i, 0, 0]))
        for i in range(3):
            w.camera_info("/cam/camera_info", 50.0 + i, CameraInfo(width=640, height=480, K=K, D=np.zeros(5)))
            w.compressed_image(
                "/cam/image/compressed", 50.0 + i, b"\xff\xd8 not decoded by info", format="jpeg"
            )
    return path


def test_info_on_a_bag(tmp_path, capsys):
    assert main(["info", str(_bag(tmp_path / "demo"))]) == 0
    out = capsys.readouterr().out
    assert out.startswith("demo: ROS 2 bag (mcap)")
    assert "duration 2.000 s" in out
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("    /")}
    assert lines["/scan"][1:] == ["sensor_msgs/msg/LaserScan", "21", "10.00"]
    assert lines["/tf_static"][1:] == ["tf2_msgs/msg/TFMessage", "1", "-"]
    assert lines["/cam/image/compressed"][1:3] == ["sensor_msgs/msg/CompressedImage", "3"]
    assert "scans /scan: 21 x 361 beams, angles -90.00..90.00 deg (increment 0.5000 deg" in out
    assert "range 0.05..8 m, frame laser, 100.0 % valid beams" in out
    assert (
        "camera /cam/camera_info: 640x480, fx 600.00 fy 601.00 cx 320.00 cy 240.00, plumb_bob (5 coefficients)"
        in out
    )
    assert "images /cam/image/compressed: 3 compressed (jpeg)" in out
    assert "tf frames: base_link, laser, odom" in out
    assert "odom -> base_link: dynamic, 21 samples" in out and "base_link -> laser: static" in out
    assert "ground truth: 21 poses in map, 2.00 m path" in out


def test_info_on_carmen_log(shared_data, capsys):
    assert main(["info", str(shared_data("carmen/aces.clf.bz2"))]) == 0
    out = capsys.readouterr().out
    assert "aces.clf.bz2: CARMEN log" in out
    assert "scans FLASER: 7374 x 180 beams, angles -90.00..89.00 deg (increment 1.0000 deg" in out
    assert "readings of 50 m mean no return" in out
    assert "odometry ODOM: 7375 poses" in out


def test_info_bad_input_one_line_exit_2(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"garbage")
    assert main(["info", str(junk)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err == "lego-slam info: error: junk.mcap: not a valid mcap file (its header is missing or corrupt)"
    assert main(["info", str(tmp_path / "missing")]) == 2
    assert "missing: no such file or folder" in capsys.readouterr().err


def test_groundtruth_out_folder_is_one_line_without_a_temporary_path(tmp_path, capsys):
    folder = tmp_path / "emptydir"
    folder.mkdir()
    assert main(["groundtruth", str(_bag(tmp_path / "demo")), "--out", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"lego-slam groundtruth: error: {folder}: is a folder; give a file name"
    assert list(folder.iterdir()) == [] and ".tmp" not in err
