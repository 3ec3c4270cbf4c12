"""lego_slam.icp: Listing 1 and the production ICP against known transforms."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.core.errors import RegistrationError
from lego_slam.icp import (
    ICPConfig,
    ICPTarget,
    best_fit_transform,
    icp,
    icp_listing1,
    nearest_neighbours_brute,
    nearest_neighbours_kdtree,
)
from lego_slam.icp.steps import p2p_step as _p2p_step
from lego_slam.icp.synthetic import corridor_scan, room_scan

# the report's day-2 test: dst is src moved by dx = 1, dy = 2 and turned 30° counter-clockwise
TRUTH = np.array([1.0, 2.0, np.deg2rad(30.0)])


@pytest.fixture(scope="module")
def synthetic():
    src = room_scan([0.0, 0.0, 0.0], n_beams=360)
    dst = geo.transform_points(TRUTH, src)  # q = R p + t
    return src, dst


@pytest.mark.parametrize("method", ["p2p", "p2l"])
@pytest.mark.parametrize("rule", ["nn", "unique"])
def test_synthetic_case_recovered_to_1e6(synthetic, method, rule):
    src, dst = synthetic
    cfg = ICPConfig(method=method, correspondence=rule, max_distance=np.inf, max_iterations=100)
    res = icp(src, dst, config=cfg)
    assert res.converged and res.ok, res.reason
    np.testing.assert_allclose(res.pose, TRUTH, atol=1e-6)
    assert abs(res.dx - 1.0) < 1e-6 and abs(res.dy - 2.0) < 1e-6 and abs(res.yaw - TRUTH[2]) < 1e-6
    assert res.rmse < 1e-6 and res.inlier_fraction == 1.0
    # the transform maps source points onto the target
    np.testing.assert_allclose(res.transform(src), dst, atol=1e-6)


def test_synthetic_inverse_relation(synthetic):
    """Swapping the roles gives the inverse transform: moving dst onto src."""
    src, dst = synthetic
    cfg = ICPConfig(method="p2p", max_distance=np.inf, max_iterations=100)
    back = icp(dst, src, config=cfg)
    np.testing.assert_allclose(back.pose, geo.inverse(TRUTH), atol=1e-6)
    np.testing.assert_allclose(back.T @ geo.se2_to_matrix(TRUTH), np.eye(3), atol=1e-6)


def test_listing1_recovers_synthetic_case_with_both_neighbour_searches(synthetic):
    src, dst = synthetic
    res = icp_listing1(src, dst, max_iterations=100)
    np.testing.assert_allclose(res.pose, TRUTH, atol=1e-6)
    assert res.errors[-1] < 1e-9 and len(res.history) == res.iterations
    sub = slice(0, None, 6)  # brute force is slow: a subset
    brute = icp_listing1(src[sub], dst[sub], max_iterations=100, neighbours="brute")
    kd = icp_listing1(src[sub], dst[sub], max_iterations=100, neighbours="kdtree")
    np.testing.assert_allclose(brute.T, kd.T, atol=1e-12)
    assert brute.iterations == kd.iterations


def test_brute_force_and_kdtree_neighbours_agree():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-5, 5, (200, 2)), rng.uniform(-5, 5, (300, 2))
    d1, i1 = nearest_neighbours_brute(a, b)
    d2, i2 = nearest_neighbours_kdtree(a, b)
    assert (i1 == i2).all()
    np.testing.assert_allclose(d1, d2, atol=1e-12)


def test_svd_step_reflection_fix_and_closed_form():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(50, 2))
    mirrored = p * [1.0, -1.0]  # a reflection: the plain SVD answer has det = -1
    U, _, Vh = np.linalg.svd((p - p.mean(0)).T @ (mirrored - mirrored.mean(0)))
    assert np.linalg.det(Vh.T @ U.T) < 0
    R, _ = best_fit_transform(p, mirrored)
    assert np.isclose(np.linalg.det(R), 1.0)
    np.testing.assert_allclose(R.T @ R, np.eye(2), atol=1e-12)
    # noisy rigid motion: SVD and the 2D closed form give the same rotation and translation
    q = geo.transform_points([0.3, -0.2, 0.7], p) + rng.normal(0, 0.01, p.shape)
    R1, t1 = best_fit_transform(p, q)
    _, R2, t2 = _p2p_step(p, q, np.ones(len(p)))
    np.testing.assert_allclose(R1, R2, atol=1e-12)
    np.testing.assert_allclose(t1, t2, atol=1e-12)


@pytest.mark.parametrize(
    ("method", "rule", "max_t", "max_deg"),
    [("p2p", "nn", 0.2, 8.0), ("p2l", "nn", 0.3, 10.0), ("p2l", "unique", 0.3, 10.0)],
)
def test_random_transforms_in_basin_recovered(method, rule, max_t, max_deg):
    """Property test: 40 random scan positions and SE(2) offsets inside each metric's basin.

    Beam angles are irregular here; with a perfectly regular fan point-to-point
    has an extra fixed point one beam step away (see the aliasing test below).
    """
    rng = np.random.default_rng(12345)
    cfg = ICPConfig(method=method, correspondence=rule, max_distance=1.0, max_iterations=100)
    for _ in range(40):
        origin = [rng.uniform(-2.0, 3.0), rng.uniform(-1.5, 0.3), rng.uniform(-np.pi, np.pi)]
        src = room_scan(origin, angles=np.sort(rng.uniform(-np.pi, np.pi, 240)))
        r = rng.uniform(0, max_t)
        phi = rng.uniform(-np.pi, np.pi)
        truth = np.array([r * np.cos(phi), r * np.sin(phi), np.deg2rad(rng.uniform(-max_deg, max_deg))])
        dst = geo.transform_points(truth, src)
        perm = rng.permutation(len(dst))  # order must not matter
        res = icp(src, dst[perm], config=cfg)
        assert res.converged, (origin, truth)
        np.testing.assert_allclose(res.pose, truth, atol=1e-6, err_msg=f"origin {origin}")


def test_regular_fan_aliasing_trap_of_point_to_point():
    """A regular beam fan turned by ~one beam step is a fixed point of p2p ICP; PL-ICP escapes it."""
    origin = [-1.0423935335882422, -1.496738135577667, 1.2445023277526674]
    truth = np.array([-0.155, -0.015, -0.101])
    src = room_scan(origin, n_beams=240)  # 1.5° between beams
    dst = geo.transform_points(truth, src)
    init = truth + [0.0, 0.0, np.deg2rad(1.2)]
    p2p = icp(src, dst, init=init, config=ICPConfig(method="p2p", correspondence="nn", max_distance=1.0))
    p2l = icp(src, dst, init=init, config=ICPConfig(method="p2l", correspondence="nn", max_distance=1.0))
    assert p2p.converged and abs(geo.wrap_angle(p2p.yaw - truth[2])) > np.deg2rad(0.5)
    np.testing.assert_allclose(p2l.pose, truth, atol=1e-6)


@pytest.mark.parametrize("method", ["p2p", "p2l"])
def test_realistic_scans_from_two_poses(method):
    """Two ray-cast scans (different beams, 1 cm noise): the relative pose to a few mm."""
    rng = np.random.default_rng(7)
    a_pose = np.array([0.0, 0.0, 0.0])
    b_pose = np.array([0.25, 0.1, np.deg2rad(8.0)])
    dst = room_scan(a_pose, n_beams=360, noise=0.01, rng=rng)
    src = room_scan(b_pose, n_beams=360, noise=0.01, rng=rng)
    res = icp(src, dst, config=ICPConfig(method=method, max_distance=0.5))
    truth = geo.relative(a_pose, b_pose)
    assert res.ok, res.reason
    assert np.hypot(*(res.pose[:2] - truth[:2])) < 0.01
    assert abs(geo.wrap_angle(res.yaw - truth[2])) < np.deg2rad(0.3)
    assert res.rmse < 0.03


def test_point_to_line_needs_fewer_iterations_than_point_to_point():
    rng = np.random.default_rng(1)
    dst = room_scan([0.0, 0.0, 0.0], n_beams=360, noise=0.005, rng=rng)
    src = room_scan([0.2, -0.1, 0.1], n_beams=360, noise=0.005, rng=rng)
    p2p = icp(src, dst, config=ICPConfig(method="p2p", eps_translation=1e-5, eps_rotation=1e-5))
    p2l = icp(src, dst, config=ICPConfig(method="p2l", eps_translation=1e-5, eps_rotation=1e-5))
    assert p2l.converged and p2p.converged
    assert p2l.iterations < p2p.iterations


def test_one_to_one_rules_never_share_a_target_point(synthetic):
    src, dst = synthetic
    dense_dst = np.repeat(dst[::4], 1, axis=0)  # fewer target points than source points
    for rule, one_to_one in (("nn", False), ("unique", True), ("mutual", True)):
        cfg = ICPConfig(method="p2p", correspondence=rule, max_distance=1.0)
        res = icp(src, dense_dst, init=TRUTH + [0.02, -0.02, 0.01], config=cfg, history=True)
        assert len(res.history) >= 1
        shared = any(len(np.unique(s.dst_idx)) < len(s.dst_idx) for s in res.history)
        assert shared != one_to_one, rule


def test_rejection_and_robust_weights_resist_outliers():
    rng = np.random.default_rng(5)
    dst = room_scan([0.0, 0.0, 0.0], n_beams=360)
    truth = np.array([0.1, 0.05, 0.04])
    src = geo.transform_points(geo.inverse(truth), dst)  # exact counterpart of dst
    clutter = rng.uniform(-0.4, 0.4, (90, 2)) + src[rng.integers(0, len(src), 90)]  # 25 % clutter near walls
    src_noisy = np.vstack([src, clutter])
    plain = icp(src_noisy, dst, config=ICPConfig(method="p2p", correspondence="nn", max_distance=np.inf))
    err_plain = np.abs(plain.pose - truth).max()
    for cfg in (
        ICPConfig(method="p2p", correspondence="nn", max_distance=np.inf, trim_fraction=0.75),
        ICPConfig(method="p2p", correspondence="nn", max_distance=0.5, robust="cauchy", robust_scale=0.01),
        ICPConfig(method="p2l", correspondence="nn", max_distance=0.5, robust="huber", robust_scale=0.01),
    ):
        res = icp(src_noisy, dst, config=cfg)
        err = np.abs(res.pose - truth).max()
        assert err < 1e-3 and err < err_plain / 10, (cfg, err, err_plain)


def test_corridor_is_flagged_degenerate_and_room_is_not():
    a = corridor_scan([0.0, 0.0, 0.0])
    b = corridor_scan([0.4, 0.0, 0.0])  # moving along the corridor changes nothing the laser sees
    for method in ("p2p", "p2l"):
        res = icp(b, a, config=ICPConfig(method=method))
        assert res.degenerate and not res.ok
        assert "degenerate" in res.reason
        assert res.condition < 1e-6
    room = icp(room_scan([0.2, 0.1, 0.05]), room_scan([0.0, 0.0, 0.0]))
    assert not room.degenerate and room.condition > 0.05


def test_too_few_points_and_no_overlap():
    pts = room_scan([0.0, 0.0, 0.0])
    with pytest.raises(RegistrationError, match="at least 10 points"):
        icp(pts[:5], pts)
    with pytest.raises(RegistrationError):
        icp(pts, pts[:3])
    far = icp(pts + [50.0, 0.0], pts, config=ICPConfig(max_distance=0.5))
    assert not far.converged and not far.ok and "correspondences" in far.reason


def test_covariance_matches_monte_carlo_spread():
    """The reported covariance agrees with the scatter of estimates over noise draws (factor < 2)."""
    rng = np.random.default_rng(11)
    clean = room_scan([0.0, 0.0, 0.0], n_beams=360)
    truth = np.array([0.05, -0.03, 0.02])
    target = ICPTarget(clean)
    est, covs = [], []
    for _ in range(40):
        src = geo.transform_points(geo.inverse(truth), clean) + rng.normal(0, 0.01, clean.shape)
        res = icp(src, target, config=ICPConfig(method="p2p", max_distance=0.3))
        est.append(res.pose)
        covs.append(res.covariance)
    emp = np.var(np.array(est), axis=0)
    pred = np.mean(covs, axis=0).diagonal()
    assert np.all(np.linalg.eigvalsh(np.mean(covs, axis=0)) > 0)
    ratio = pred / emp
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


def test_history_and_result_views(synthetic):
    src, dst = synthetic
    res = icp(src, dst, config=ICPConfig(method="p2p", max_distance=np.inf), history=True)
    assert len(res.history) == res.iterations
    np.testing.assert_allclose(res.history[0].T, np.eye(3))
    rmses = [s.rmse for s in res.history]
    assert all(b <= a + 1e-12 for a, b in zip(rmses, rmses[1:]))  # p2p ICP never increases its error
    np.testing.assert_allclose(geo.se2_to_matrix(res.pose), res.T, atol=1e-12)
    assert icp(src, dst, config=ICPConfig(method="p2p", max_distance=np.inf)).history is None


def test_config_validation():
    with pytest.raises(ValueError, match="method"):
        ICPConfig(method="p2plane")
    with pytest.raises(ValueError, match="correspondence"):
        ICPConfig(correspondence="all")
    with pytest.raises(ValueError, match="trim_fraction"):
        ICPConfig(trim_fraction=0.0)
    assert ICPConfig().with_(method="p2p").method == "p2p"


def test_prior_fills_the_direction_a_corridor_leaves_open():
    a = corridor_scan([0.0, 0.0, 0.0])
    b = corridor_scan([0.4, 0.05, 0.02])  # truth: 0.4 m along, 5 cm across, 0.02 rad
    truth = np.array([0.4, 0.05, 0.02])
    odo = np.array([0.37, 0.0, 0.0])  # the wheels: 3 cm short, no sideways motion, no turn
    info = 0.02**2 * np.diag([1 / 0.05**2, 1 / 0.05**2, 1 / 0.2**2])
    plain = icp(b, a, odo, ICPConfig(method="p2l"))
    with_prior = icp(b, a, odo, ICPConfig(method="p2l"), prior=(odo, info))
    assert plain.degenerate and with_prior.degenerate  # the scan alone still cannot fix x
    # across the corridor and in heading the scan wins; along it the prior does
    assert abs(with_prior.dy - truth[1]) < 2e-3 and abs(with_prior.yaw - truth[2]) < 2e-3
    assert abs(with_prior.dx - odo[0]) < 0.01
