"""Loop-closure candidates by proximity and their verification through a matcher."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lego_slam.core.errors import RegistrationError
from lego_slam.core.geometry import compose, relative, se2_to_matrix
from lego_slam.icp import ICPConfig
from lego_slam.posegraph import PoseGraph, PoseGraphError, optimize
from lego_slam.posegraph.loop_closure import (
    LoopMatchConfig,
    LoopSearchConfig,
    add_loop_closures,
    icp_matcher,
    proximity_candidates,
    verify_candidates,
)
from lego_slam.posegraph.synthetic import ManhattanConfig, manhattan_graph


def brute_force_pairs(p, r, gap, max_yaw=None, growth=0.0, cap=np.inf):
    path = np.r_[0.0, np.cumsum(np.hypot(*np.diff(p[:, :2], axis=0).T))]
    out = []
    for j in range(len(p)):
        for i in range(j):
            radius = min(r + growth * (path[j] - path[i]), cap)
            ok = j - i >= gap and np.hypot(*(p[j, :2] - p[i, :2])) <= radius
            if max_yaw is not None:
                ok &= abs((p[j, 2] - p[i, 2] + np.pi) % (2 * np.pi) - np.pi) <= max_yaw
            if ok:
                out.append((i, j))
    return sorted(out)


@pytest.mark.slow
def test_candidates_match_brute_force():
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(0, 10, (400, 2)), rng.uniform(-np.pi, np.pi, 400)]
    for r, gap, yaw in ((0.7, 5, None), (1.5, 50, 0.5)):
        search = LoopSearchConfig(max_distance=r, min_index_gap=gap, max_yaw_difference=yaw)
        got = proximity_candidates(p, search)
        assert sorted(map(tuple, got.tolist())) == brute_force_pairs(p, r, gap, yaw)
        assert len(got) > 10 and np.all(np.diff(got[:, 1]) >= 0)
    # a radius that grows with the distance travelled between the two keyframes, capped
    q = np.c_[np.cumsum(rng.normal(0, 0.1, (300, 2)), axis=0), np.zeros(300)]
    growing = LoopSearchConfig(max_distance=0.3, min_index_gap=5, path_growth=0.02, max_radius=0.8)
    got = proximity_candidates(q, growing)
    want = brute_force_pairs(q, 0.3, 5, growth=0.02, cap=0.8)
    assert sorted(map(tuple, got.tolist())) == want
    assert len(want) > len(brute_force_pairs(q, 0.3, 5)) > 0


def test_candidates_per_node_limit_newest_node_and_exclusions():
    rng = np.random.default_rng(1)
    p = np.c_[rng.uniform(0, 5, (300, 2)), np.zeros(300)]
    search = LoopSearchConfig(max_distance=1.0, min_index_gap=10)
    full = proximity_candidates(p, search)
    nearest = proximity_candidates(p, LoopSearchConfig(max_distance=1.0, min_index_gap=10, max_per_node=2))
    for j in np.unique(full[:, 1]):
        mine = full[full[:, 1] == j]
        d = np.hypot(*(p[mine[:, 0], :2] - p[j, :2]).T)
        want = mine[np.argsort(d, kind="stable")[:2]]
        np.testing.assert_array_equal(nearest[nearest[:, 1] == j], want)
    newest = proximity_candidates(p, search, nodes=[299])
    np.testing.assert_array_equal(newest, full[full[:, 1] == 299])
    skip = {tuple(full[0])}
    fewer = proximity_candidates(p, search, exclude=skip)
    assert len(fewer) == len(full) - 1 and tuple(full[0]) not in set(map(tuple, fewer.tolist()))
    with pytest.raises(PoseGraphError, match="shape"):
        proximity_candidates(np.zeros((4, 2)))


def test_fake_matcher_closes_the_loops():
    """Candidates from the drifted estimate, verified by a matcher that sees the truth."""
    rng = np.random.default_rng(2)
    full, truth = manhattan_graph(200, rng, ManhattanConfig(grid=5))
    odo = PoseGraph()  # the same graph with the odometry edges only
    for p in full.poses:
        odo.add_node(p)
    odo.fix(0)
    for e in full.edges:
        if e.kind == "odometry":
            odo.add_odometry_edge(e.i, e.j, e.z, e.information)
    info = np.diag([400.0, 400.0, 1e4])
    calls = []

    def match(i, j, guess):
        calls.append((i, j, guess))
        true_rel = relative(truth[i], truth[j])
        overlap = np.hypot(*true_rel[:2]) < 0.5  # scans overlap only when really close
        return compose(true_rel, rng.normal(0, [0.05, 0.05, 0.01])), info, overlap

    cand = proximity_candidates(
        odo.poses, LoopSearchConfig(max_distance=1.5, min_index_gap=10, max_per_node=3)
    )
    closures = add_loop_closures(odo, cand, match)
    assert len(calls) == len(cand) and len(closures) == len(cand)
    np.testing.assert_allclose(calls[0][2], relative(odo.poses[cand[0, 0]], odo.poses[cand[0, 1]]))
    ok = [c for c in closures if c.accepted]
    assert len(ok) >= 20 and any(not c.accepted and c.reason == "fitness test failed" for c in closures)
    assert [e.kind for e in odo.edges].count("loop") == len(ok)
    assert all(odo.edges[c.edge].robust and odo.edges[c.edge].i == c.i for c in ok)
    before = np.abs(odo.poses[:, :2] - truth[:, :2]).max()
    after = np.abs(optimize(odo, kernel="dcs").poses[:, :2] - truth[:, :2]).max()
    assert after < before / 3


def test_verification_gate_and_matcher_errors():
    poses = np.array([[0, 0, 0], [1, 0, 0], [0.1, 0, 0.05]])
    info = np.eye(3) * 100

    def match(i, j, guess):
        if j == 1:
            raise RegistrationError("too few points in scan 1")
        return compose(guess, [0.4, 0.0, 0.0]), info, True

    res = verify_candidates(poses, [[0, 1], [0, 2]], match, max_correction=(0.3, 0.2))
    assert not res[0].accepted and "too few points" in res[0].reason and res[0].z is None
    assert not res[1].accepted and res[1].reason.startswith("moved 0.400 m")
    res = verify_candidates(poses, [[0, 2]], match, max_correction=(0.5, 0.2))
    assert res[0].accepted and res[0].reason == ""


def test_icp_matcher_adapts_an_icp_result():
    """The adapter's conventions, with a stand-in ICP: scan j is the source, scan i the target."""
    truth_rel = np.array([0.5, -0.2, 0.3])
    seen = {}

    def fake_icp(source, target, init=None, config=None):
        seen.update(source=source, target=target, init=init)
        return SimpleNamespace(
            T=se2_to_matrix(truth_rel),
            covariance=np.diag([1e-4, 4e-4, 1e-6]),
            converged=True,
            degenerate=False,
            rmse=0.02,
            inlier_fraction=0.9,
        )

    scans = [np.full((5, 2), k, dtype=float) for k in range(3)]
    match = icp_matcher(scans, LoopMatchConfig(max_rmse=0.05), icp=fake_icp)
    z, info, ok = match(0, 2, np.zeros(3))
    assert ok and seen["source"] is scans[2] and seen["target"] is scans[0]
    np.testing.assert_allclose(z, truth_rel, atol=1e-12)
    np.testing.assert_allclose(info, np.diag([1e4, 2.5e3, 1e6]), rtol=1e-9)
    floor = LoopMatchConfig(covariance_floor=np.diag([1e-4, 1e-4, 1e-6]))
    floored = icp_matcher(scans, floor, icp=fake_icp)(0, 2, np.zeros(3))
    np.testing.assert_allclose(floored[1], np.diag([5e3, 2e3, 5e5]), rtol=1e-9)
    assert not icp_matcher(scans, LoopMatchConfig(max_rmse=0.01), icp=fake_icp)(0, 2, np.zeros(3))[2]
    assert not icp_matcher(scans, LoopMatchConfig(min_inlier_fraction=0.95), icp=fake_icp)(0, 2, np.zeros(3))[
        2
    ]


def test_icp_matcher_with_the_kit_icp_closes_a_loop_in_the_room():
    """End to end: simulated scans around a loop, drifting odometry, ICP-verified loop closures."""
    from lego_slam.icp.synthetic import room_scan
    from lego_slam.posegraph.keyframes import chain_graph

    rng = np.random.default_rng(5)
    a = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    truth = np.c_[np.cos(a), -0.5 + np.sin(a), a + np.pi / 2]
    scans = [room_scan(p, n_beams=360, noise=0.005, rng=rng) for p in truth]
    rel = relative(truth[:-1], truth[1:])
    odo = [truth[0]]
    for z in rel:  # odometry with a heading bias: the loop does not close (0.4 m, 0.45 rad off)
        odo.append(compose(odo[-1], z + [0.0, 0.0, 0.01] + rng.normal(0, [0.01, 0.01, 0.002])))
    odo = np.array(odo)
    graph = chain_graph(odo, information=np.diag([1e4, 1e4, 2.5e5]))
    cand = proximity_candidates(
        graph.poses, LoopSearchConfig(max_distance=0.6, min_index_gap=30, max_per_node=2)
    )
    match = icp_matcher(scans, LoopMatchConfig(max_rmse=0.05))
    closures = add_loop_closures(graph, cand, match, max_correction=(1.0, 0.6))
    ok = [c for c in closures if c.accepted]
    assert len(ok) >= 3
    for c in ok:  # every accepted ICP loop closure is right to a few centimetres
        d = relative(relative(truth[c.i], truth[c.j]), c.z)
        assert np.hypot(d[0], d[1]) < 0.03 and abs(d[2]) < 0.01
    res = optimize(graph, kernel="dcs")
    before = np.abs(odo[:, :2] - truth[:, :2]).max()
    after = np.abs(res.poses[:, :2] - truth[:, :2]).max()
    assert before > 0.2 and after < before / 4
    assert np.all(res.weights[[c.edge for c in ok]] > 0.5)
    # ICP's covariance is tight (sub-millimetre) and the drift large, so at the odometry guess
    # every good loop closure looks like an outlier: DCS at its final width from the start
    # rejects them all, which is why the kernel is graduated by default
    plain_dcs = optimize(graph, kernel="dcs", kernel_anneal=None)
    assert np.all(plain_dcs.weights[[c.edge for c in ok]] < 1e-6)
    assert np.abs(plain_dcs.poses[:, :2] - truth[:, :2]).max() > 0.9 * before


def test_submap_points_places_neighbours_in_the_centre_frame():
    from lego_slam.core.geometry import inverse, transform_points
    from lego_slam.posegraph.loop_closure import submap_points

    rng = np.random.default_rng(3)
    world = rng.uniform(-5, 5, (30, 2))
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.3], [2.0, -0.5, -0.4], [3.0, 0.0, 1.0]])
    # each keyframe sees the same world points in its own frame
    local = [transform_points(inverse(p), world) for p in poses]
    sub = submap_points(local, poses, 1, 1)
    assert sub.shape == (90, 2)  # keyframes 0, 1, 2
    expect = local[1]
    for k in range(3):
        np.testing.assert_allclose(sub[30 * k : 30 * (k + 1)], expect, atol=1e-12)
    assert submap_points(local, poses, 0, 0).shape == (30, 2)
    assert submap_points(local, poses, 3, 5).shape == (120, 2)  # clipped at both ends


def test_kit_matcher_reuses_prepared_targets_with_the_same_results():
    """icp_matcher with the kit ICP prepares each target once; a target whose points moved is prepared again."""
    from lego_slam.icp import icp
    from lego_slam.icp.synthetic import room_scan
    from lego_slam.posegraph.loop_closure import submap_points

    rng = np.random.default_rng(8)
    truth = np.c_[np.linspace(0.0, 1.2, 9), 0.1 * np.sin(np.arange(9)), 0.05 * np.arange(9)]
    scans = [room_scan(p, n_beams=240, noise=0.005, rng=rng) for p in truth]
    poses = truth.copy()

    def target(i):
        return submap_points(scans, poses, i, 1)

    calls = []

    def array_icp(src, dst, init=None, config=None):  # a fresh target every call: the reference
        calls.append(type(dst))
        return icp(src, np.asarray(dst), init=init, config=config)

    cfg = LoopMatchConfig(max_rmse=0.05, wide_icp=ICPConfig(max_distance=3.0))
    cached, fresh = (
        icp_matcher(scans, cfg, target=target),
        icp_matcher(scans, cfg, target=target, icp=array_icp),
    )
    for step in range(3):
        for i, j in ((1, 6), (1, 7), (2, 7), (1, 8)):
            guess = relative(poses[i], poses[j]) + [0.05, -0.04, 0.02 * step]
            a, b = cached(i, j, guess), fresh(i, j, guess)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])
            assert a[2] == b[2]
        poses[:, :2] += rng.normal(0.0, 0.01, (len(poses), 2))  # an optimisation moved the submaps
    assert calls and all(t is np.ndarray for t in calls)
