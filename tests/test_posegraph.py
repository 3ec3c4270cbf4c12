"""Pose graph, g2o files and the sparse optimiser: known answers and analytic checks."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.geometry import compose, relative, wrap_angle
from lego_slam.posegraph import (
    OptimizerConfig,
    PoseGraph,
    PoseGraphError,
    format_g2o,
    information_from_covariance,
    linearize,
    optimize,
    read_g2o,
    write_g2o,
)
from lego_slam.posegraph.kernels import kernel_cost, kernel_weight
from lego_slam.posegraph.keyframes import chain_graph, select_keyframes
from lego_slam.posegraph.linearize import errors, log_chart


def square_loop(n_side: int = 5, side: float = 2.0) -> np.ndarray:
    """Poses around a square, counter-clockwise, ``4 * n_side`` of them."""
    poses = []
    p = np.zeros(3)
    step = [side / n_side, 0.0, 0.0]
    for _ in range(4):
        for k in range(n_side):
            poses.append(p.copy())
            p = compose(p, step)
            if k == n_side - 1:
                p = compose(p, [0.0, 0.0, np.pi / 2])
    return np.array(poses)


def exact_graph(truth: np.ndarray, loops: list[tuple[int, int]], info=None) -> PoseGraph:
    g = PoseGraph()
    for p in truth:
        g.add_node(p)
    om = np.diag([100.0, 100.0, 400.0]) if info is None else info
    for k in range(len(truth) - 1):
        g.add_odometry_edge(k, k + 1, relative(truth[k], truth[k + 1]), om)
    for i, j in loops:
        g.add_loop_edge(i, j, relative(truth[i], truth[j]), om)
    return g


# ----------------------------------------------------------------------------- graph
def test_information_from_covariance_inverts_and_guards():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + 0.1 * np.eye(3)
    np.testing.assert_allclose(information_from_covariance(cov) @ cov, np.eye(3), atol=1e-9)
    # a degenerate ICP covariance (no spread along a corridor) still gives a finite SPD matrix
    info = information_from_covariance(np.diag([1e-4, 0.0, 1e-6]), min_variance=1e-10)
    assert np.all(np.isfinite(info)) and np.linalg.eigvalsh(info)[0] > 0
    assert info[1, 1] == pytest.approx(1e10)
    with pytest.raises(PoseGraphError, match="positive semi-definite"):
        information_from_covariance(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(PoseGraphError, match="3x3"):
        information_from_covariance(np.eye(2))


def test_graph_builds_nodes_edges_and_flags():
    g = PoseGraph()
    a = g.add_node([0, 0, 0], stamp=1.5, scan_index=7)
    b = g.add_node([1, 0, 4.0])  # yaw wrapped
    assert g.poses[1, 2] == pytest.approx(4.0 - 2 * np.pi)
    k0 = g.add_odometry_edge(a, b, [1, 0, 0], covariance=np.diag([0.01, 0.01, 0.001]))
    k1 = g.add_loop_edge(b, a, [-1, 0, 0], np.eye(3))
    assert g.edges[k0].kind == "odometry" and not g.edges[k0].robust
    assert g.edges[k1].kind == "loop" and g.edges[k1].robust
    np.testing.assert_allclose(g.edges[k0].information, np.diag([100.0, 100.0, 1000.0]))
    assert g.stamps[0] == 1.5 and np.isnan(g.stamps[1]) and g.scan_indices.tolist() == [7, -1]
    assert g.index_of(1) == 1
    with pytest.raises(PoseGraphError, match="duplicate node id 1"):
        g.add_node([0, 0, 0], node_id=1)
    with pytest.raises(PoseGraphError, match="no node with id 9"):
        g.index_of(9)
    g.edges[k1].enabled = False
    assert len(g.edge_arrays().i) == 1 and len(g.edge_arrays(include_disabled=True).i) == 2
    with pytest.raises(PoseGraphError, match="out of range"):
        g.add_odometry_edge(0, 5, [0, 0, 0])
    with pytest.raises(PoseGraphError, match="not symmetric"):
        g.add_loop_edge(0, 1, [0, 0, 0], [[1, 2, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(PoseGraphError, match="kind"):
        g.add_edge(0, 1, [0, 0, 0], kind="gps")


# ----------------------------------------------------------------------------- g2o
def test_g2o_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    truth = square_loop()
    g = exact_graph(truth + rng.normal(0, 0.05, truth.shape), [(0, 19), (3, 12)])
    a = rng.normal(size=(3, 3))
    g.add_loop_edge(2, 9, rng.normal(size=3), a @ a.T + np.eye(3))
    g.fix(0)
    path = write_g2o(tmp_path / "sq.g2o", g)
    back = read_g2o(path)
    assert back.n_nodes == g.n_nodes and back.n_edges == g.n_edges and back.fixed == {0}
    np.testing.assert_array_equal(back.poses, g.poses)
    for e, f in zip(g.edges, back.edges):
        assert (e.i, e.j, e.kind) == (f.i, f.j, f.kind)
        np.testing.assert_array_equal(e.z, f.z)
        np.testing.assert_array_equal(e.information, f.information)
    assert format_g2o(back) == path.read_text()
    assert list(tmp_path.iterdir()) == [path]  # atomic write leaves no temporary behind


def test_g2o_keeps_ids_and_reads_comments(tmp_path):
    p = tmp_path / "ids.g2o"
    p.write_text(
        "# a comment\nVERTEX_SE2 10 0 0 0\nVERTEX_SE2 20 1 0 0\n\n"
        "EDGE_SE2 10 20 1 0 0 1 0 0 1 0 1  # trailing comment\nFIX 10\n"
    )
    g = read_g2o(p)
    assert g.node_ids == [10, 20] and g.fixed == {0} and g.edges[0].kind == "loop"
    assert "EDGE_SE2 10 20 " in format_g2o(g)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("VERTEX_SE2 0 0 0\n", r"bad\.g2o:1: VERTEX_SE2 needs"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 0 1 0 0\n", r"bad\.g2o:2: duplicate vertex id 0"),
        ("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n", r"bad\.g2o:2: edge refers to vertex 1"),
        (
            "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0 0\nEDGE_SE2 0 1 1 0 x 1 0 0 1 0 1\n",
            r"bad\.g2o:3: .*not a number",
        ),
        (
            "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1\n",
            r"bad\.g2o:3: .*semi-definite",
        ),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_XY 1 0 0\n", r"bad\.g2o:2: unsupported g2o element 'VERTEX_XY'"),
        ("VERTEX_SE2 0 0 0 0\nFIX 3\n", r"bad\.g2o:2: FIX refers to unknown vertex 3"),
        ("# empty\n", r"bad\.g2o: no VERTEX_SE2"),
    ],
)
def test_g2o_malformed_input_names_file_and_line(tmp_path, text, match):
    p = tmp_path / "bad.g2o"
    p.write_text(text)
    with pytest.raises(PoseGraphError, match=match):
        read_g2o(p)


def test_g2o_missing_file(tmp_path):
    with pytest.raises(PoseGraphError, match="nope.g2o: cannot read"):
        read_g2o(tmp_path / "nope.g2o")


# ----------------------------------------------------------------------------- optimiser
def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(7)
    poses = rng.normal(0, 2.0, (6, 3))
    poses[:, 2] = rng.uniform(-3, 3, 6)
    i, j = np.array([0, 1, 2, 5, 3]), np.array([1, 3, 4, 0, 2])
    z = rng.normal(0, 1.0, (5, 3))
    e, A, B = linearize(poses, i, j, z)
    h = 1e-6
    for n in range(len(i)):
        for J, node in ((A, i[n]), (B, j[n])):
            for k in range(3):
                dp, dm = poses.copy(), poses.copy()
                dp[node, k] += h
                dm[node, k] -= h
                ep = linearize(dp, i[[n]], j[[n]], z[[n]])[0][0]
                em = linearize(dm, i[[n]], j[[n]], z[[n]])[0][0]
                num = (ep - em) / (2 * h)
                num[2] = wrap_angle(ep[2] - em[2]) / (2 * h)
                np.testing.assert_allclose(J[n][:, k], num, atol=1e-6)
    # the error agrees with the geometry module's relative(): inverse(Z) ⊕ inverse(X_i) ⊕ X_j
    np.testing.assert_allclose(e, relative(z, relative(poses[i], poses[j])), atol=1e-12)
    # the GTSAM-style logarithm chart: Jacobians by finite differences too
    e_log, A_log, _ = linearize(poses, i, j, z, error="log")
    for k in range(3):
        dp, dm = poses.copy(), poses.copy()
        dp[i[0], k] += h
        dm[i[0], k] -= h
        num = (errors(dp, i[:1], j[:1], z[:1], "log") - errors(dm, i[:1], j[:1], z[:1], "log"))[0] / (2 * h)
        np.testing.assert_allclose(A_log[0][:, k], num, atol=1e-6)


def se2_exp(v: np.ndarray) -> np.ndarray:
    """Exponential map of twists ``[vx, vy, w]`` (E, 3) → poses (reference formula)."""
    w = v[:, 2]
    a, b = np.sin(w) / w, (1 - np.cos(w)) / w
    return np.stack([a * v[:, 0] - b * v[:, 1], b * v[:, 0] + a * v[:, 1], w], -1)


def test_log_chart_inverts_the_exponential_map():
    rng = np.random.default_rng(4)
    v = np.c_[rng.normal(0, 2, (200, 2)), rng.uniform(-3.1, 3.1, 200)]
    v[:5, 2] = [1e-9, -1e-7, 5e-5, -9e-5, 2e-4]  # the small-angle series branch and its edge
    log, F = log_chart(se2_exp(v))
    np.testing.assert_allclose(log, v, atol=1e-10)
    h = 1e-6
    t = se2_exp(v[:20])
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        num = (log_chart(t + d)[0] - log_chart(t - d)[0]) / (2 * h)
        np.testing.assert_allclose(F[:20, :, k], num, atol=1e-6)


@pytest.mark.parametrize("method", ["dogleg", "lm", "gn"])
def test_square_loop_recovers_exact_poses(method):
    truth = square_loop()
    g = exact_graph(truth, [(19, 0), (4, 14)])
    rng = np.random.default_rng(11)
    init = truth + np.c_[rng.normal(0, 0.3, (20, 2)), rng.normal(0, 0.2, 20)]
    init[0] = truth[0]
    res = optimize(g, method=method, initial=init)
    assert res.converged, res.message
    assert res.chi2[0] > 1e3 and res.final_chi2 < 1e-16
    np.testing.assert_allclose(res.poses[:, :2], truth[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(res.poses[:, 2] - truth[:, 2]), 0, atol=1e-9)
    assert np.all(np.diff(res.cost) <= 1e-9 * res.cost[0])  # LM and GN both descend here


def test_gauge_fixed_node_stays_and_graph_untouched():
    truth = square_loop()
    g = exact_graph(truth, [(19, 0)])
    g.set_poses(truth + np.random.default_rng(2).normal(0, 0.1, truth.shape))
    g.fix(5)
    before = g.poses
    res = optimize(g)
    np.testing.assert_array_equal(res.poses[5], before[5])
    np.testing.assert_array_equal(g.poses, before)
    # the solution is the truth moved rigidly so that node 5 sits where it was held
    moved = compose(before[5], relative(truth[5], truth))
    np.testing.assert_allclose(res.poses[:, :2], moved[:, :2], atol=1e-8)


def test_disconnected_node_is_a_clear_error():
    g = exact_graph(square_loop(), [])
    g.add_node([5.0, 5.0, 0.0])
    for method in ("gn", "lm"):
        with pytest.raises(PoseGraphError, match=r"not connected to a fixed node.*node 20"):
            optimize(g, method=method)


def test_kernels_are_consistent_with_their_weights():
    s = np.sort(np.random.default_rng(5).uniform(0.0, 50.0, 500))
    h = 1e-6
    for kernel, width in (("huber", 1.5), ("cauchy", 2.0), ("dcs", 1.0)):
        numeric = (kernel_cost(kernel, s + h, width) - kernel_cost(kernel, s - h, width)) / (2 * h)
        w = kernel_weight(kernel, s, width)
        np.testing.assert_allclose(numeric, w, atol=1e-6)
        assert np.all(w <= 1.0) and np.all(w > 0.0) and np.all(np.diff(w) <= 1e-15)
        np.testing.assert_allclose(kernel_cost(kernel, s[:3] * 1e-3, width), s[:3] * 1e-3, rtol=1e-4)
    assert kernel_cost("dcs", np.array([1e9]), 1.0)[0] == pytest.approx(3.0)
    with pytest.raises(ValueError, match="unknown robust kernel"):
        kernel_weight("tukey", s, 1.0)


def test_params_validation():
    g = exact_graph(square_loop(), [])
    with pytest.raises(PoseGraphError, match="method"):
        optimize(g, OptimizerConfig(method="sgd"))
    with pytest.raises(PoseGraphError, match="robust kernel"):
        optimize(g, kernel="tukey")
    with pytest.raises(PoseGraphError, match="kernel_width"):
        optimize(g, kernel="huber", kernel_width=0.0)
    with pytest.raises(PoseGraphError, match="kernel_anneal"):
        optimize(g, kernel="dcs", kernel_anneal=0.5)
    with pytest.raises(PoseGraphError, match="error must be"):
        optimize(g, error="quat")


# ----------------------------------------------------------------------------- keyframes
def test_keyframes_by_distance_rotation_and_time():
    # straight 2 m at 0.05 m per pose, then a turn on the spot by 90 degrees in 5-degree steps
    line = np.c_[np.arange(41) * 0.05, np.zeros(41), np.zeros(41)]
    turn = np.c_[np.full(18, 2.0), np.zeros(18), np.deg2rad(np.arange(1, 19) * 5.0)]
    poses = np.r_[line, turn]
    keys = select_keyframes(poses, min_distance=0.5, min_rotation=np.deg2rad(30))
    assert keys.tolist() == [0, 10, 20, 30, 40, 46, 52, 58]
    stamps = np.arange(len(poses)) * 0.1
    keys_t = select_keyframes(poses, min_distance=10.0, min_rotation=10.0, stamps=stamps, max_interval=2.0)
    np.testing.assert_array_equal(keys_t, [0, 20, 40, 58])
    with pytest.raises(PoseGraphError, match="shape"):
        select_keyframes(np.zeros((0, 3)))


def test_chain_graph_reproduces_its_poses():
    rng = np.random.default_rng(8)
    poses = np.cumsum(rng.normal(0, 0.3, (30, 3)), axis=0)
    poses[:, 2] = wrap_angle(poses[:, 2])
    covs = [np.diag([0.01, 0.02, 0.001])] * 29
    g = chain_graph(poses, covariances=covs, stamps=np.arange(30.0), scan_indices=np.arange(30) * 4)
    assert g.fixed == {0} and g.n_edges == 29 and g.chi2() < 1e-20
    np.testing.assert_allclose(g.odometry_chain(), poses, atol=1e-12)
    np.testing.assert_allclose(g.edges[3].information, np.diag([100.0, 50.0, 1000.0]))
    assert g.scan_indices[5] == 20 and g.stamps[5] == 5.0
    traj = g.trajectory(g.poses + [1.0, 0.0, 0.0], name="opt")
    np.testing.assert_allclose(traj.se2[:, 0], poses[:, 0] + 1.0)
    np.testing.assert_allclose(traj.stamps, np.arange(30.0))
    assert traj.name == "opt" and traj.frame_id == "map"
    with pytest.raises(PoseGraphError, match="stamp"):
        chain_graph(poses).trajectory()
    with pytest.raises(PoseGraphError, match="29 covariances"):
        chain_graph(poses, covariances=covs[:3])
