"""Keyframe pose-graph SLAM on simulated scans: ICP edges, incremental loop closing."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.geometry import compose, relative
from lego_slam.icp.synthetic import room_scan
from lego_slam.posegraph import PoseGraphError
from lego_slam.posegraph.slam import SlamConfig, posegraph_slam


@pytest.fixture(scope="module")
def two_laps():
    """Two laps of a 1 m circle in the ICP test room; odometry with a heading bias."""
    rng = np.random.default_rng(5)
    a = np.linspace(0, 4 * np.pi, 160, endpoint=False)
    truth = np.c_[np.cos(a), -0.5 + np.sin(a), a + np.pi / 2]
    scans = [room_scan(p, n_beams=360, noise=0.005, rng=rng) for p in truth]
    odo = [truth[0]]
    for z in relative(truth[:-1], truth[1:]):
        odo.append(compose(odo[-1], z + [0.0, 0.0, 0.005] + rng.normal(0, [0.005, 0.005, 0.002])))
    return truth, scans, np.array(odo), np.arange(160) * 0.1


@pytest.mark.slow
def test_posegraph_slam_closes_the_loops(two_laps):
    truth, scans, odo, stamps = two_laps
    cfg = SlamConfig(keyframe_distance=0.15, loop_max_distance=0.8, loop_min_gap=10)
    res = posegraph_slam(scans, odo, stamps, config=cfg)
    k = res.keyframes
    assert res.result.converged and res.n_loops >= 20
    assert res.graph.scan_indices.tolist() == k.tolist()
    np.testing.assert_array_equal(res.graph.stamps, stamps[k])
    err_odo = np.abs(odo[k, :2] - truth[k, :2]).max()
    err_icp = np.abs(res.initial[:, :2] - truth[k, :2]).max()
    err_slam = np.abs(res.poses[:, :2] - truth[k, :2]).max()
    assert err_odo > 0.5  # the wheel odometry is far off after two laps
    assert err_slam < 0.02 and err_slam < err_icp / 3  # loop closing beats ICP chaining
    assert all(res.graph.edges[c.edge].kind == "loop" for c in res.closures if c.accepted)
    traj = res.graph.trajectory()
    assert len(traj) == len(k)
    dense = res.dense_poses(odo)
    np.testing.assert_allclose(dense[k], res.poses, atol=1e-12)
    assert dense.shape == odo.shape and np.abs(dense[:, :2] - truth[:, :2]).max() < 0.03


@pytest.mark.slow
def test_posegraph_slam_on_odometry_edges(two_laps):
    """Edges from the given poses (a good lidar odometry's job): loop closures remove the drift."""
    truth, scans, odo, stamps = two_laps
    cfg = SlamConfig(
        keyframe_distance=0.15,
        loop_max_distance=0.8,
        loop_min_gap=10,
        odometry_edges="odometry",
        odometry_sigma=(0.01, 0.01, 0.005),
    )
    res = posegraph_slam(scans, odo, stamps, config=cfg)
    k = res.keyframes
    assert res.icp_failures == 0 and res.n_loops >= 20
    np.testing.assert_allclose(res.initial, odo[k], atol=1e-9)  # the chain is the odometry itself
    err_odo = np.abs(odo[k, :2] - truth[k, :2]).max()
    assert np.abs(res.poses[:, :2] - truth[k, :2]).max() < err_odo / 10


def test_posegraph_slam_checks_its_input(two_laps):
    truth, scans, odo, stamps = two_laps
    with pytest.raises(PoseGraphError, match="need N scans"):
        posegraph_slam(scans[:10], odo, stamps)
    with pytest.raises(PoseGraphError, match="odometry_edges"):
        posegraph_slam(scans, odo, stamps, config=SlamConfig(odometry_edges="wheels"))
