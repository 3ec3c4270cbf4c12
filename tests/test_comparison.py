"""Every method on room_loop against its ground truth (lego_slam.report.comparison): the issue's judged figures.

One run of :func:`compare_methods` (about 20 s) serves every test of this file.
ACES and Intel: ``tests/benchmarks/bench_slam.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.core.errors import RecordingError
from lego_slam.evaluation import ate, drift, rpe
from lego_slam.grid import GridSpec, world_map
from lego_slam.io import open_recording
from lego_slam.report.comparison import METHODS, compare_methods, map_score
from lego_slam.sim.world import load_world

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def loop():
    rec = open_recording(data.path("bags/room_loop"))
    return rec, compare_methods(rec, load_world(data.path("worlds/room.yaml")))


def _rows(cmp):
    return {r["name"]: r for r in cmp.rows()}


def test_slam_beats_icp_odometry_threefold(loop):
    rows = _rows(loop[1])
    slam, icp = rows["pose-graph SLAM"]["ate_rmse_m"], rows["ICP odometry"]["ate_rmse_m"]
    assert slam <= 0.03  # the issue: SLAM ATE <= 3 cm
    assert slam * 3 <= icp  # ... and at least 3x better than ICP odometry alone
    assert loop[1].slam.slam.n_loops >= 30  # the loops were closed, not just the odometry kept
    # the expected order of the kit's methods
    assert rows["wheel odometry"]["ate_rmse_m"] > 3 * rows["gyro-fused odometry"]["ate_rmse_m"]
    assert rows["pose-graph SLAM"]["ate_rmse_m"] < rows["gyro-fused odometry"]["ate_rmse_m"]
    assert rows["ArUco localisation"]["ate_rmse_m"] < rows["wheel odometry"]["ate_rmse_m"]
    assert rows["ArUco localisation"]["ate_rmse_m"] <= 0.02  # issue 8: within 2 cm (measured 0.8)


def test_slam_map_close_to_ground_truth_pose_map(loop):
    rows = _rows(loop[1])
    slam, truth = rows["pose-graph SLAM"], rows["ground-truth poses"]
    assert truth["map_precision"] > 0.95 and truth["map_recall"] > 0.95
    assert slam["map_precision"] >= truth["map_precision"] - 0.02
    assert slam["map_recall"] >= truth["map_recall"] - 0.02
    assert slam["map_free_iou"] >= truth["map_free_iou"] - 0.03
    assert rows["wheel odometry"]["map_precision"] < slam["map_precision"] - 0.2  # doubled walls


def test_table_agrees_with_evaluation(loop):
    """Every number of the table is what lego_slam.evaluation gives on the same trajectory."""
    rec, cmp = loop
    gt = rec.ground_truth
    rows = _rows(cmp)
    assert [r["name"] for r in cmp.rows()] == [*METHODS, "ground-truth poses"]
    for name, run in cmp.runs.items():
        r = rows[name]
        a = ate(run.trajectory, gt)
        assert r["ate_rmse_m"] == pytest.approx(a.translation.rmse, rel=1e-12)
        assert r["ate_rot_rmse_deg"] == pytest.approx(a.rotation.rmse, rel=1e-12)
        assert r["rpe_trans_rmse_m"] == pytest.approx(rpe(run.trajectory, gt, delta=1.0).translation.rmse)
        assert r["drift_percent"] == pytest.approx(drift(run.trajectory, gt).drift_percent)
        assert r["ms_per_frame"] == pytest.approx(1e3 * run.seconds / run.frames)
        # the aligned trajectory the maps were built from is the ATE fit applied
        e = np.linalg.norm(
            cmp.aligned[name].interpolate(a.stamps).positions - gt.interpolate(a.stamps).positions,
            axis=1,
        )
        assert np.sqrt(np.mean(e**2)) == pytest.approx(a.translation.rmse, rel=1e-3)
    assert cmp.runs["pose-graph SLAM"].frames == len(rec.scan())
    assert cmp.runs["ArUco localisation"].frames == len(rec.image().stamps)
    md = cmp.to_markdown()
    assert md.count("\n") == 1 + len(METHODS) + 1 and "| pose-graph SLAM | " in md


def test_needs_ground_truth(shared_data):
    rec = open_recording(shared_data("rosbag1/laser_scan_matcher_demo.bag"))
    with pytest.raises(RecordingError, match="ground_truth"):
        compare_methods(rec, load_world(data.path("worlds/room.yaml")))


def test_a_map_from_every_second_scan():
    """``map_stride`` / ``stride``: fewer scans, the same walls; a stride below 1 is refused."""
    rec = open_recording(data.path("bags/room_loop"))
    world = load_world(data.path("worlds/room.yaml"))
    spec = GridSpec.covering(np.array(world.bounds()).reshape(-1, 2), 0.05, margin=0.5)
    truth = world_map(world, spec)
    _, every = map_score(rec, rec.ground_truth, spec, truth)
    _, second = map_score(rec, rec.ground_truth, spec, truth, stride=2)
    assert second.occupied_precision > 0.9 and second.free_iou > every.free_iou - 0.05
    with pytest.raises(ValueError, match="stride"):
        map_score(rec, rec.ground_truth, spec, truth, stride=0)
