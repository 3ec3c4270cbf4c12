"""The plain ICP loop ('nn' pairs, no trimming or robust kernel, no history) gives the general loop's results.

:func:`lego_slam.icp.icp` runs plain configurations through a faster loop
(:func:`lego_slam.icp.core._iterate_plain`): an incremental nearest-neighbour
search and closed-form sums with numpy, or one compiled call per iteration
where numba is installed.  ``history=True`` still runs the general loop, so
each test compares the two on the same inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lego_slam.core import geometry as geo
from lego_slam.icp import ICPConfig, ICPTarget, compiled, core, icp
from lego_slam.icp.steps import (
    eig3_sym,
    inv3_sym,
    p2l_step,
    p2l_step_gram,
    p2p_step,
    p2p_step_sums,
)
from lego_slam.icp.synthetic import corridor_scan, room_scan

PLAIN = {
    "p2p": ICPConfig(method="p2p", correspondence="nn", max_distance=0.5, max_iterations=30),
    "p2l": ICPConfig(method="p2l", correspondence="nn", max_distance=0.5, max_iterations=30),
}


@pytest.fixture(scope="module")
def room_pairs():
    """Consecutive and three-apart scans of the bundled room_loop bag (base frame) and a guess near the truth."""
    from lego_slam.core import data
    from lego_slam.icp.scan import scan_points
    from lego_slam.io import open_recording
    from lego_slam.io.frames import robot_scans

    rec = open_recording(data.path("bags/room_loop"))
    scans, mount = robot_scans(rec, rec.scan())
    gt = rec.ground_truth.interpolate(scans.stamps).se2
    rng = np.random.default_rng(7)
    out = []
    for k in np.linspace(5, len(scans) - 8, 6).astype(int):
        for gap in (1, 3):
            truth = geo.relative(gt[k], gt[k + gap])
            guess = truth + rng.normal(0.0, [0.03, 0.03, 0.02])
            out.append((scan_points(scans, k + gap, mount=mount), scan_points(scans, k, mount=mount), guess))
    return out


def _same(a, b, *, atol: float = 1e-9) -> None:
    """Two ICPResults agree: transform to ``atol`` (m, rad), the rest to rounding."""
    np.testing.assert_allclose(a.T, b.T, rtol=0, atol=atol)
    assert (a.iterations, a.converged, a.n_inliers, a.degenerate, a.remapped) == (
        b.iterations,
        b.converged,
        b.n_inliers,
        b.degenerate,
        b.remapped,
    )
    assert a.reason == b.reason
    np.testing.assert_allclose(a.rmse, b.rmse, rtol=1e-7)
    np.testing.assert_allclose(a.condition, b.condition, rtol=1e-6, atol=1e-12)
    for x, y in ((a.covariance, b.covariance), (a.hessian, b.hessian), (a.eigenvalues, b.eigenvalues)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-6 * np.abs(y).max())


@pytest.mark.parametrize("method", ["p2p", "p2l"])
def test_plain_loop_gives_the_general_loops_results_on_real_scans(room_pairs, method):
    for src, dst, guess in room_pairs:
        for ordered in (True, False):  # beam normals, PCA normals
            target = ICPTarget(dst, ordered=ordered)
            for init in (None, guess):
                plain = icp(src, target, init, PLAIN[method])
                general = icp(src, target, init, PLAIN[method], history=True)
                assert len(general.history) == general.iterations
                _same(plain, general)


@pytest.mark.parametrize(
    "changes",
    [
        {"coarse_stride": 3, "fine_iterations": 1, "eps_translation": 1e-4, "eps_rotation": 1e-4},
        {"max_distance": np.inf, "max_iterations": 50},
        {"max_distance": 0.1, "min_points": 200},  # too few pairs: the reason is the same
        {"degeneracy_remap": False},
    ],
)
def test_plain_loop_options_and_map_frames(room_pairs, changes):
    """Coarse-to-fine, no gate, too few pairs, remapping off; and a target 250 m from the origin."""
    far = np.array([250.0, -180.0, 2.0])
    for method in ("p2p", "p2l"):
        cfg = PLAIN[method].with_(**changes)
        for src, dst, guess in room_pairs[:4]:
            for pose, target in ((np.zeros(3), dst), (far, geo.transform_points(far, dst))):
                init = geo.compose(pose, guess)
                _same(icp(src, target, init, cfg), icp(src, target, init, cfg, history=True))


def test_plain_loop_with_a_prior_and_on_a_degenerate_corridor():
    a = corridor_scan([0.0, 0.0, 0.0])
    b = corridor_scan([0.4, 0.05, 0.02])
    guess = [0.37, 0.0, 0.0]
    cfg = PLAIN["p2l"]
    res = icp(b, a, guess, cfg)
    assert res.degenerate and res.remapped and abs(res.dx - 0.37) < 2e-3  # the wheels' guess along it
    ref = icp(b, a, guess, cfg, history=True)
    np.testing.assert_allclose(res.T, ref.T, atol=1e-9)
    np.testing.assert_allclose(
        np.abs(res.degenerate_directions), np.abs(ref.degenerate_directions), atol=1e-9
    )
    prior = (np.array([0.38, 0.04, 0.02]), np.diag([40.0, 40.0, 100.0]))
    _same(icp(b, a, guess, cfg, prior=prior), icp(b, a, guess, cfg, prior=prior, history=True))
    rng = np.random.default_rng(3)
    src, dst = (
        room_scan([0.2, 0.1, 0.05], noise=0.01, rng=rng),
        room_scan([0.0, 0.0, 0.0], noise=0.01, rng=rng),
    )
    prior = (np.array([0.19, 0.11, 0.05]), np.diag([20.0, 20.0, 50.0]))
    _same(icp(src, dst, None, cfg, prior=prior), icp(src, dst, None, cfg, prior=prior, history=True))


def test_compiled_pair_finder_gives_the_same_results(room_pairs, monkeypatch):
    """The compiled kernels (numba, or the same functions as plain Python without it) against the general loop."""
    monkeypatch.setattr(core, "_pairs_finder", compiled.CompiledPairs)
    for method in ("p2p", "p2l"):
        for src, dst, guess in room_pairs[:2]:
            src = src[::4]  # plain Python kernels are slow
            target = ICPTarget(dst, ordered=True)
            _same(
                icp(src, target, guess, PLAIN[method]), icp(src, target, guess, PLAIN[method], history=True)
            )


def test_compiled_kd_tree_finds_the_nearest_point_inside_the_gate():
    rng = np.random.default_rng(11)
    pts = np.vstack(
        [rng.uniform(-3, 3, (150, 2)), np.column_stack([np.linspace(-3, 3, 60), np.full(60, 1.0)])]
    )
    queries = rng.uniform(-4, 4, (300, 2))
    tp, nodes, split, order = ICPTarget(pts).compiled_tree()
    assert sorted(order.tolist()) == list(range(len(pts)))  # a permutation
    stack, lower = np.zeros(64, np.int64), np.zeros(64)
    for gate in (0.2, np.inf):
        d, j = cKDTree(pts).query(queries, distance_upper_bound=gate)
        for (qx, qy), dk, jk in zip(queries, d, j):
            d2, row = compiled.kd_nearest(qx, qy, (gate * gate, -1), (tp, nodes, split), stack, lower)
            if np.isinf(dk):
                assert row == -1
            else:
                assert order[row] == jk and math.isclose(math.sqrt(d2), dk, rel_tol=1e-12)


def test_incremental_neighbour_search_is_exact_as_points_move():
    """_Nearest searches again only where the nearest point may have changed: the answers equal cKDTree's."""
    rng = np.random.default_rng(5)
    target = ICPTarget(room_scan([0.0, 0.0, 0.0], noise=0.01, rng=rng))
    points, _, _ = target.tables(PLAIN["p2p"])
    src = room_scan([0.1, 0.05, 0.03], noise=0.01, rng=rng)
    nearest = core._Nearest(target.tree, points, 0.3)
    pose = np.array([0.08, 0.04, 0.02])
    for step in range(25):
        pose += rng.normal(0.0, [0.004, 0.004, 0.002]) * (0.8**step)
        moved = geo.transform_points(pose, src)
        j, q = nearest(moved)
        d, want = target.tree.query(moved, distance_upper_bound=0.3)
        np.testing.assert_array_equal(j, want)
        inside = np.isfinite(d)
        np.testing.assert_array_equal(q[inside], target.points[want[inside]])


def test_closed_form_steps_equal_the_array_steps():
    rng = np.random.default_rng(9)
    p = rng.normal(0, 2, (80, 2)) + [30.0, -12.0]
    q = geo.transform_points([0.1, -0.2, 0.05], p) + rng.normal(0, 0.01, p.shape)
    theta, R, t = p2p_step(p, q)
    sums = p.sum(0).tolist(), q.sum(0).tolist(), (p.T @ q).tolist()
    th2, tx, ty, shift = p2p_step_sums(len(p), *sums)
    assert math.isclose(theta, th2, abs_tol=1e-12) and np.allclose(t, [tx, ty], atol=1e-10)
    c = p.mean(0)
    assert math.isclose(shift, np.hypot(*(R @ c + t - c)), abs_tol=1e-10)
    # point-to-line, with remapping and a prior
    n = rng.normal(size=(80, 2))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    r = np.einsum("ij,ij->i", n, p - q)
    W = np.column_stack([np.ones(80), p, n, n[:, 1] * p[:, 0] - n[:, 0] * p[:, 1], r])
    G = (W.T @ W).tolist()
    prior = (np.array([0.1, -0.2, 0.05]), np.diag([5.0, 5.0, 9.0]), (0.0, 0.0, 0.0))
    for pr in (None, prior):
        th, tt, sh = p2l_step(p, n, r, None, pr, 2e-3)
        th2, tx, ty, sh2 = p2l_step_gram(G, pr, 2e-3)
        assert math.isclose(th, th2, abs_tol=1e-10) and np.allclose(tt, [tx, ty], atol=1e-9)
        assert math.isclose(sh, sh2, abs_tol=1e-9)


def test_closed_form_symmetric_3x3_eigenvalues_and_inverse():
    rng = np.random.default_rng(2)
    mats = [np.diag([3.0, 1.0, 2.0]), np.diag([1e-9, 5.0, 5.0]), np.ones((3, 3))]
    for _ in range(50):
        A = rng.normal(size=(3, 3))
        mats.append(A @ A.T + np.diag(rng.uniform(0, 1, 3)))
    for H in mats:
        h = (H[0, 0], H[0, 1], H[0, 2], H[1, 1], H[1, 2], H[2, 2])
        np.testing.assert_allclose(eig3_sym(h), np.linalg.eigvalsh(H), rtol=0, atol=1e-12 * np.abs(H).max())
        inv = inv3_sym(h)
        if np.linalg.matrix_rank(H) < 3:
            assert inv is None or not np.all(np.isfinite(inv))
            continue
        a, b, c, e, f, i = inv
        np.testing.assert_allclose(np.array([[a, b, c], [b, e, f], [c, f, i]]) @ H, np.eye(3), atol=1e-8)


@pytest.mark.parametrize("correspondence", ["nn", "unique"])
def test_compiled_pairs_are_the_kd_tree_pairs(correspondence):
    """ICPTarget.compiled_pairs (the general loop's point-to-line pairs) equal the cKDTree search's,
    one-to-one pairs keeping each target point's closest source point as a stable sort does."""
    rng = np.random.default_rng(4)
    target = ICPTarget(np.vstack([room_scan([0.0, 0.0, 0.0], noise=0.01, rng=rng) for _ in range(3)]))
    src = room_scan([0.1, 0.05, 0.03], noise=0.01, rng=rng)
    src = np.vstack([src, src[:40]])  # duplicated points: ties, the first in source order wins
    assert not target.normals_for(ICPConfig())[1].all()  # some pairs are dropped for their normal
    for gate in (0.05, 0.5, np.inf):
        cfg = ICPConfig(correspondence=correspondence, max_distance=gate)
        for pose in ([0.1, 0.05, 0.03], [0.4, -0.3, 0.2]):
            moved = geo.transform_points(pose, src)
            n, si, di = target.compiled_pairs(moved, cfg)
            want_si, want_di, _, want_n = core._match_kdtree(moved, target, cfg)
            ok = target.normals_for(cfg)[1][want_di]  # point-to-line: pairs with a usable normal
            want_si, want_di = want_si[ok], want_di[ok]
            assert n == want_n
            np.testing.assert_array_equal(si, want_si)
            np.testing.assert_array_equal(di, want_di)


def test_compiled_unique_runs_the_plain_loop_with_the_general_loops_results(room_pairs):
    """ICPConfig.compiled_unique: one-to-one pairs through the compiled plain loop, results equal to rounding."""
    for method in ("p2p", "p2l"):
        cfg = PLAIN[method].with_(correspondence="unique", compiled_unique=True)
        assert core._plain(cfg) == (compiled.numba is not None)
        assert not core._plain(cfg.with_(compiled_unique=False))
        for src, dst, guess in room_pairs[:4]:
            target = ICPTarget(dst)
            _same(icp(src, target, guess, cfg), icp(src, target, guess, cfg, history=True))


def _fields(r):
    return (r.T.tolist(), r.iterations, r.converged, r.n_inliers, r.rmse, r.reason, r.degenerate, r.remapped)


def test_the_whole_loop_in_one_compiled_call_takes_the_same_steps(room_pairs, monkeypatch):
    """``kd_iterate`` against one compiled call per iteration: the same floats, also where a
    point-to-line step is handed back to Python (a corridor) and where the pairs run out."""
    if compiled.numba is None:
        pytest.skip("numba is not installed: the plain loop runs one call per iteration anyway")
    few = ICPConfig(method="p2p", correspondence="nn", max_distance=0.05, max_iterations=30, min_points=500)
    cases = [(src, dst, guess, PLAIN[m]) for src, dst, guess in room_pairs for m in ("p2p", "p2l")]
    cases.append(
        (corridor_scan([0.4, 0.05, 0.02]), corridor_scan([0.0, 0.0, 0.0]), [0.37, 0.0, 0.0], PLAIN["p2l"])
    )
    cases.append((room_pairs[0][0], room_pairs[0][1], room_pairs[0][2] + [0.05, 0.0, 0.05], few))
    whole = [_fields(icp(src, dst, guess, cfg)) for src, dst, guess, cfg in cases]
    monkeypatch.delattr(compiled.CompiledPairs, "iterate")
    stepwise = [_fields(icp(src, dst, guess, cfg)) for src, dst, guess, cfg in cases]
    assert whole == stepwise
    assert any("correspondences" in w[5] for w in whole)  # the pairs ran out in one case
    assert whole[-2][7]  # the corridor was remapped: its steps went back to Python
