"""Pose-graph optimisation on real and simulated graphs: intel.g2o against GTSAM, false loop closures."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.posegraph import optimize, read_g2o
from lego_slam.posegraph.synthetic import ManhattanConfig, add_false_loops, manhattan_graph

INTEL = "posegraph/intel.g2o"


@pytest.fixture(scope="module")
def manhattan():
    graph, truth = manhattan_graph(300, np.random.default_rng(0), ManhattanConfig(grid=6))
    return graph, truth


def test_manhattan_graph_is_consistent_with_its_truth(manhattan):
    graph, truth = manhattan
    assert graph.n_nodes == 300 and sum(e.kind == "loop" for e in graph.edges) > 100
    res = optimize(graph)
    assert res.converged
    # noise drawn from the stated covariances: χ² of the truth ≈ number of residuals (3 per edge)
    dof = 3 * graph.n_edges
    assert abs(graph.chi2(truth) - dof) < 5 * np.sqrt(2 * dof)
    # and the optimum is close to the truth while dead reckoning is far from it
    assert np.abs(res.poses[:, :2] - truth[:, :2]).max() < 0.3
    assert np.abs(graph.poses[:, :2] - truth[:, :2]).max() > 0.5


def test_false_loop_closures_are_rejected_by_dcs(manhattan):
    graph, truth = manhattan
    clean = optimize(graph)
    clean_dcs = optimize(graph, kernel="dcs")
    bad = graph.copy()
    false = add_false_loops(bad, 10, np.random.default_rng(1), truth=truth)
    plain = optimize(bad)
    robust = optimize(bad, kernel="dcs")
    assert robust.converged and clean_dcs.converged
    # without a kernel the ten wrong edges bend the map by metres
    assert np.abs(plain.poses[:, :2] - clean.poses[:, :2]).max() > 1.0
    # with DCS the result is the clean robust optimum to micrometres, within 2 cm of the
    # clean least-squares optimum (whose own error against the truth is ~0.1 m)
    assert np.abs(robust.poses[:, :2] - clean_dcs.poses[:, :2]).max() < 1e-4
    assert np.abs(robust.poses[:, :2] - clean.poses[:, :2]).max() < 0.02
    assert robust.weights[false].max() < 1e-4
    good_loops = [k for k, e in enumerate(bad.edges) if e.kind == "loop" and k not in false]
    assert np.median(robust.weights[good_loops]) == 1.0
    assert np.all(robust.weights[[k for k, e in enumerate(bad.edges) if e.kind == "odometry"]] == 1.0)


@pytest.mark.parametrize("kernel", ["cauchy", "huber"])
def test_other_kernels_limit_false_loops(manhattan, kernel):
    graph, truth = manhattan
    clean = optimize(graph)
    bad = graph.copy()
    false = add_false_loops(bad, 10, np.random.default_rng(1), truth=truth)
    plain = np.abs(optimize(bad).poses[:, :2] - clean.poses[:, :2]).max()
    res = optimize(bad, kernel=kernel)
    dev = np.abs(res.poses[:, :2] - clean.poses[:, :2]).max()
    # both help a lot; Huber is not redescending, so a wrong edge keeps pulling
    assert dev < plain / 10
    assert res.weights[false].max() < (1e-2 if kernel == "cauchy" else 0.1)


def test_disabled_edges_are_ignored(manhattan):
    graph, truth = manhattan
    bad = graph.copy()
    false = add_false_loops(bad, 5, np.random.default_rng(2), truth=truth)
    for k in false:
        bad.edges[k].enabled = False
    a, b = optimize(graph), optimize(bad)
    np.testing.assert_allclose(a.poses, b.poses, atol=1e-12)
    assert np.all(b.weights[false] == 0.0) and np.all(b.edge_chi2[false] > 100.0)


def test_intel_converges_with_every_method(shared_data):
    graph = read_g2o(shared_data(INTEL))
    assert (graph.n_nodes, graph.n_edges) == (1228, 1483)
    res = {m: optimize(graph, method=m) for m in ("dogleg", "gn")}
    for r in res.values():
        assert r.converged, r.message
        assert r.final_chi2 < 1e-4 * r.chi2[0]
    a, b = res["dogleg"].final_chi2, res["gn"].final_chi2
    assert abs(a - b) < 1e-9 * a
    # at the optimum the per-edge χ² sum to the total and the plain kernel weighs every edge 1
    assert res["dogleg"].edge_chi2.sum() == pytest.approx(a, rel=1e-12)
    assert np.all(res["dogleg"].weights == 1.0)


@pytest.mark.slow
def test_intel_matches_gtsam(shared_data):
    gtsam = pytest.importorskip(
        "gtsam", reason="GTSAM (pip install gtsam==4.3.0) is the reference solver for intel.g2o"
    )
    path = shared_data(INTEL)
    graph = read_g2o(path)
    factors, initial = gtsam.readG2o(str(path), False)
    n = graph.n_nodes

    def values(poses):
        v = gtsam.Values()
        for k, p in enumerate(poses):
            v.insert(k, gtsam.Pose2(*p))
        return v

    # same problem: GTSAM's BetweenFactorPose2 error is Log(Z⁻¹ X_i⁻¹ X_j) with the information
    # over (x, y, theta) and error() = ½χ², so our "log" chart must give twice its error
    ours0 = optimize(graph, error="log", max_iterations=0).chi2[0]
    assert ours0 == pytest.approx(2 * factors.error(initial), rel=1e-10)
    factors.add(
        gtsam.PriorFactorPose2(0, initial.atPose2(0), gtsam.noiseModel.Diagonal.Sigmas(np.full(3, 1e-6)))
    )
    params = gtsam.DoglegParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-15)
    params.setMaxIterations(200)
    params.setLinearSolverType("MULTIFRONTAL_QR")  # GTSAM's Cholesky declares this graph indeterminate
    ref = gtsam.DoglegOptimizer(factors, initial, params).optimize()
    ref_cost = 2 * factors.error(ref)
    res = optimize(graph, error="log")
    assert res.converged
    assert res.final_chi2 == pytest.approx(ref_cost, rel=1e-6)
    assert 2 * factors.error(values(res.poses)) == pytest.approx(res.final_chi2, rel=1e-9)
    ref_poses = np.array([[ref.atPose2(k).x(), ref.atPose2(k).y(), ref.atPose2(k).theta()] for k in range(n)])
    assert np.abs(ref_poses[:, :2] - res.poses[:, :2]).max() < 1e-3


@pytest.mark.slow
def test_intel_false_loop_closures_are_rejected(shared_data):
    """Ten wrong loop closures, as confident as a typical good one, injected into the real graph."""
    graph = read_g2o(shared_data(INTEL))
    clean = optimize(graph)
    bad = graph.copy()
    false = add_false_loops(
        bad, 10, np.random.default_rng(1), truth=clean.poses, information=np.diag([100.0, 100.0, 1000.0])
    )
    plain = optimize(bad)
    robust = optimize(bad, kernel="dcs")
    assert robust.converged
    assert np.abs(plain.poses[:, :2] - clean.poses[:, :2]).max() > 5.0
    assert np.abs(robust.poses[:, :2] - clean.poses[:, :2]).max() < 5e-3
    assert robust.weights[false].max() < 1e-3
