"""Wheel odometry: known answers, integrators, covariance, parameters."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.errors import CalibrationError
from lego_slam.odometry import (
    DiffDriveParams,
    WheelNoise,
    WheelReadings,
    body_increments,
    compare_integrators,
    integrate,
    odometry_from_wheels,
    propagate,
    sample_wheel_noise,
    velocities,
    wheel_increments,
)

P = DiffDriveParams()  # r = 0.028 m, b = 0.125 m, 360 ticks/rev


def _wheels_for(v, w, dt, n, p=P):
    """Cumulative wheel angles (rad) of n steps at forward speed v and yaw rate w."""
    dl = (v - w * p.track_width / 2) * dt / p.wheel_radius_left
    dr = (v + w * p.track_width / 2) * dt / p.wheel_radius_right
    return np.column_stack([np.arange(n + 1) * dl, np.arange(n + 1) * dr])


@pytest.mark.parametrize("method", ["exact", "midpoint", "euler"])
def test_straight_line_is_exact_for_all_methods(method):
    # 10 wheel turns forward: 10 * 2 pi r
    wheels = np.linspace(0, 20 * np.pi, 101)[:, None] * [1.0, 1.0]
    t = odometry_from_wheels(WheelReadings(np.arange(101) * 0.1, wheels), P, method=method)
    np.testing.assert_allclose(t.se2[-1], [10 * 2 * np.pi * 0.028, 0.0, 0.0], atol=1e-12)


def test_ticks_straight_line():
    ticks = np.column_stack([np.arange(0, 3601, 36), np.arange(0, 3601, 36)])
    t = odometry_from_wheels(WheelReadings(np.arange(len(ticks)) * 0.1, ticks, units="ticks"), P)
    assert t.se2[-1, 0] == pytest.approx(10 * 2 * np.pi * 0.028, abs=1e-12)


@pytest.mark.parametrize("method", ["exact", "midpoint", "euler"])
def test_turn_in_place(method):
    # wheels in opposite directions: a full turn needs each wheel to roll pi*b
    phi = np.pi * P.track_width / P.wheel_radius
    wheels = np.linspace(0, 1, 51)[:, None] * [-phi, phi]
    poses = integrate(*body_increments(wheel_increments(wheels), P), method=method)
    np.testing.assert_allclose(poses[-1], [0.0, 0.0, 2 * np.pi], atol=1e-12)
    np.testing.assert_allclose(poses[:, :2], 0.0, atol=1e-12)


def test_circle_of_known_radius_exact_integration():
    # v = 0.1 m/s, w = 0.2 rad/s -> radius 0.5 m, centre (0, 0.5); coarse 1 s steps
    v, w, dt, n = 0.1, 0.2, 1.0, 20
    t = odometry_from_wheels(
        WheelReadings(np.arange(n + 1) * dt, _wheels_for(v, w, dt, n)), P, method="exact"
    )
    th = w * dt * np.arange(n + 1)
    expect = np.column_stack([0.5 * np.sin(th), 0.5 - 0.5 * np.cos(th)])
    np.testing.assert_allclose(t.positions[:, :2], expect, atol=1e-12)
    # every pose lies on the circle
    np.testing.assert_allclose(np.hypot(t.positions[:, 0], t.positions[:, 1] - 0.5), 0.5, atol=1e-12)


def test_euler_error_shrinks_linearly_with_step_midpoint_quadratically():
    v, w, T = 0.1, 0.5, 2 * np.pi / 0.5  # one full circle of radius 0.2 m
    errs = {}
    for n in (50, 100):
        ds = np.full(n, v * T / n)
        dth = np.full(n, w * T / n)
        errs[n] = compare_integrators(ds, dth).summary()
        # exact integration closes the circle
        assert np.abs(compare_integrators(ds, dth).exact[-1, :2]).max() < 1e-12
    # (a full circle closes even for Euler by symmetry: compare the largest deviation)
    assert errs[50]["euler_max_m"] / errs[100]["euler_max_m"] == pytest.approx(2.0, rel=0.05)
    assert errs[50]["midpoint_max_m"] / errs[100]["midpoint_max_m"] == pytest.approx(4.0, rel=0.05)
    assert errs[100]["euler_max_m"] > 100 * errs[100]["midpoint_max_m"]


def test_velocities():
    ds, dth = np.array([0.1, 0.2]), np.array([0.0, 0.5])
    v, w = velocities(np.array([0.0, 0.5, 1.0]), ds, dth)
    np.testing.assert_allclose(v, [0.2, 0.4])
    np.testing.assert_allclose(w, [0.0, 1.0])


def test_unequal_wheels_curve_the_path():
    p = P.with_errors(left=-0.01, right=0.0)
    wheels = np.linspace(0, 20 * np.pi, 101)[:, None] * [1.0, 1.0]
    t = odometry_from_wheels(WheelReadings(np.arange(101) * 0.1, wheels), p)
    # right wheel larger -> turns left, heading = (dR - dL)/b
    assert t.se2[-1, 2] == pytest.approx(0.01 * 0.028 * 20 * np.pi / 0.125, rel=1e-12)
    assert t.se2[-1, 1] > 0


def test_covariance_matches_monte_carlo():
    # an S-curve, then check the propagated covariance against 4000 noisy runs
    n = 60
    dphi = np.column_stack([np.full(n, 0.5), np.full(n, 0.5)])
    dphi[:20, 1] += 0.2
    dphi[40:, 0] += 0.3
    noise = WheelNoise(k_left=2e-5, k_right=1e-5)
    poses, covs = propagate(dphi, P, noise)
    samples = sample_wheel_noise(dphi, P, noise, 4000, np.random.default_rng(0))
    # the mean differs from the noise-free path by less than 4 standard errors (+ linearisation bias)
    assert np.all(np.abs(samples.mean(0) - poses[-1]) < 4 * np.sqrt(np.diag(covs[-1]) / 4000) + 1e-4)
    S = np.cov(samples.T)
    sd = np.sqrt(np.diag(covs[-1]))
    np.testing.assert_allclose(np.sqrt(np.diag(S)), sd, rtol=0.06)
    corr_model = covs[-1] / np.outer(sd, sd)
    corr_mc = S / np.outer(np.sqrt(np.diag(S)), np.sqrt(np.diag(S)))
    np.testing.assert_allclose(corr_mc, corr_model, atol=0.05)
    # uncertainty only grows
    assert np.all(np.diff(np.trace(covs, axis1=1, axis2=2)) >= 0)


def test_params_yaml_forms(tmp_path):
    flat = tmp_path / "r.yaml"
    DiffDriveParams(0.03, 0.031, 0.2, 720).to_yaml(flat)
    assert DiffDriveParams.from_yaml(flat) == DiffDriveParams(0.03, 0.031, 0.2, 720)
    robot = tmp_path / "ev3.yaml"
    robot.write_text(
        "robot:\n  wheel_radius: 0.028\n  track_width: 0.125\n  ticks_per_rev: 360\n"
        "  left_radius_error: -0.012\n  right_radius_error: -0.01\n  track_error: 0.025\n"
    )
    assert DiffDriveParams.from_yaml(robot) == DiffDriveParams()
    true = DiffDriveParams.from_yaml(robot, which="true")
    assert true.wheel_radius_left == pytest.approx(0.028 * 0.988)
    assert true.track_width == pytest.approx(0.125 * 1.025)
    bad = tmp_path / "bad.yaml"
    bad.write_text("wheel_radius: 0.028\n")
    with pytest.raises(CalibrationError, match="bad.yaml.*track_width"):
        DiffDriveParams.from_yaml(bad)
    with pytest.raises(CalibrationError, match="positive"):
        DiffDriveParams(-0.01)
