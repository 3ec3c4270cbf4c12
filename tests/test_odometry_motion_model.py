"""The odometry motion model (Probabilistic Robotics §5.4): sampler versus likelihood."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from lego_slam.odometry.motion_model import (
    OdometryAlphas,
    compose_delta,
    decompose,
    delta_variances,
    motion_model_odometry,
    propagate_particles,
    sample_motion_model_odometry,
)

ALPHAS = OdometryAlphas(0.05, 0.02, 0.02, 0.01)
U = (np.array([0.5, -0.2, 0.3]), np.array([1.3, 0.4, 0.9]))
X0 = np.array([0.0, 0.0, 0.0])


def test_decompose_roundtrip_and_pure_rotation():
    rng = np.random.default_rng(1)
    a = rng.uniform(-2, 2, (100, 3))
    b = rng.uniform(-2, 2, (100, 3))
    back = compose_delta(a, decompose(a, b))
    np.testing.assert_allclose(back[:, :2], b[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.exp(1j * back[:, 2]), np.exp(1j * b[:, 2]), atol=1e-12)
    np.testing.assert_allclose(decompose(X0, np.array([0.0, 0.0, 1.0])), [0.0, 0.0, 1.0])


def test_zero_noise_sampler_reproduces_odometry_motion():
    x = np.array([2.0, 1.0, -1.0])
    s = sample_motion_model_odometry(U, x, (0, 0, 0, 0), np.random.default_rng(0), n=5)
    expect = compose_delta(x, decompose(*U))
    np.testing.assert_allclose(s, np.broadcast_to(expect, (5, 3)), atol=1e-12)


@pytest.fixture(scope="module")
def draws():
    return sample_motion_model_odometry(U, X0, ALPHAS, np.random.default_rng(42), n=20000)


def test_sampled_deltas_follow_the_model_distributions(draws):
    # Kolmogorov-Smirnov: each recovered delta is Gaussian with the model's mean and variance
    d = decompose(*U)
    sd = np.sqrt(delta_variances(d, ALPHAS))
    got = decompose(X0, draws)
    for k in range(3):
        res = stats.kstest(got[:, k], "norm", args=(d[k], sd[k]))
        assert res.pvalue > 0.01, (k, res)
    # chi-square of the translation histogram against the Gaussian's bin probabilities
    edges = d[1] + sd[1] * np.linspace(-3, 3, 13)
    obs, _ = np.histogram(got[:, 1], edges)
    p = np.diff(stats.norm.cdf(edges, d[1], sd[1]))
    expected = p / p.sum() * obs.sum()
    assert stats.chisquare(obs, expected).pvalue > 0.01
    # and a wrong variance is rejected: the test has teeth
    assert stats.kstest(got[:, 1], "norm", args=(d[1], 1.3 * sd[1])).pvalue < 1e-6


def test_likelihood_is_the_density_of_the_sampler(draws):
    # integrate the likelihood (as a density over x, y, theta: divide by delta_trans) on a grid:
    # it must integrate to 1 and have the sample mean and covariance of 20000 draws
    lo, hi = draws.min(0), draws.max(0)
    pad = 0.15 * (hi - lo)
    axes = [np.linspace(lo[k] - pad[k], hi[k] + pad[k], 70) for k in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    dtrans = decompose(X0, G)[:, 1]
    dens = motion_model_odometry(G, U, X0, ALPHAS, variance_from="measured") / dtrans
    cell = np.prod([a[1] - a[0] for a in axes])
    w = dens * cell
    assert w.sum() == pytest.approx(1.0, abs=0.01)
    mean = (w[:, None] * G).sum(0) / w.sum()
    cov = ((G - mean).T * w) @ (G - mean) / w.sum()
    np.testing.assert_allclose(mean, draws.mean(0), atol=3e-3)
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), draws.std(0), rtol=0.03)
    corr = cov / np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    np.testing.assert_allclose(corr, np.corrcoef(draws.T), atol=0.02)


def test_likelihood_book_variant_peaks_at_the_odometry_motion():
    expect = compose_delta(X0, decompose(*U))
    p0 = motion_model_odometry(expect, U, X0, ALPHAS)
    for dx in ([0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]):
        assert motion_model_odometry(expect + dx, U, X0, ALPHAS) < p0
    # book and measured-variance variants agree at the odometry motion itself
    assert motion_model_odometry(expect, U, X0, ALPHAS, variance_from="measured") == pytest.approx(p0)


def test_banana_clouds_grow_and_bend():
    # drive 2 m straight along x with heading noise dominating (alpha2 large, alpha3 small)
    odo = np.column_stack([np.linspace(0, 2, 21), np.zeros(21), np.zeros(21)])
    clouds = propagate_particles(
        odo, (0.01, 0.05, 0.001, 0.001), np.random.default_rng(3), 2000, keep_every=5
    )
    spread = [np.trace(np.cov(c[:, :2].T)) for c in clouds]
    assert len(clouds) == 5 and np.all(np.diff(spread) > 0)
    last = clouds[-1]
    # across-track spread dominates, and the cloud bends back: the further sideways, the shorter
    assert last[:, 1].std() > 3 * last[:, 0].std()
    assert np.corrcoef(last[:, 0], last[:, 1] ** 2)[0, 1] < -0.5
