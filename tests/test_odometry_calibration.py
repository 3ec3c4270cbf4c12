"""Odometry calibration: least squares against a reference, and UMBmark."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.errors import CalibrationError
from lego_slam.core.trajectory import Trajectory
from lego_slam.odometry import DiffDriveParams, WheelReadings, odometry_from_wheels
from lego_slam.odometry.calibration import calibrate_wheels
from lego_slam.odometry.umbmark import run_umbmark, simulate_square, umbmark

NOMINAL = DiffDriveParams()
TRUE = NOMINAL.with_errors(left=-0.012, right=-0.010, track=0.025)


def _drive(rng, n=6000, dt=0.025):
    """Wheel angles of a random teleop-like run (straight bits, turns, spins) and the true trajectory."""
    v = np.repeat(rng.choice([0.0, 0.1, 0.15, 0.05], n // 80), 80)[:n]
    w = np.repeat(rng.choice([0.0, 0.0, 0.6, -0.6, 0.3], n // 80), 80)[:n]
    b = TRUE.track_width
    dl = (v - w * b / 2) * dt / TRUE.wheel_radius_left
    dr = (v + w * b / 2) * dt / TRUE.wheel_radius_right
    ang = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack([dl, dr]), 0)])
    t = dt * np.arange(n + 1)
    return t, ang


def test_calibration_recovers_true_geometry_exactly_without_noise():
    wheels = WheelReadings(*_drive(np.random.default_rng(0)))
    gt = odometry_from_wheels(wheels, TRUE).with_name("truth")
    res = calibrate_wheels(wheels, gt, NOMINAL)
    for k, v in res.params.relative_error(TRUE).items():
        assert abs(v) < 1e-6, k
    # the closed-form linear start is already close (midpoint vs exact arc only)
    for k, v in res.linear.relative_error(TRUE).items():
        assert abs(v) < 1e-3, k
    assert res.rms_calibrated["xy_m"] < 1e-6 < res.rms_nominal["xy_m"]


def test_calibration_with_noisy_reference_and_encoder_quantisation():
    rng = np.random.default_rng(1)
    t, ang = _drive(rng)
    gt = odometry_from_wheels(WheelReadings(t, ang), TRUE)
    noisy = gt.se2 + rng.normal(0, [0.003, 0.003, 0.003], gt.se2.shape)  # 3 mm, 0.17 deg reference noise
    ref = Trajectory.from_se2(t, noisy, name="noisy reference")
    ticks = np.round(ang / (2 * np.pi) * 360)  # 1-degree EV3 encoders
    res = calibrate_wheels(WheelReadings(t, ticks, units="ticks"), ref, NOMINAL)
    for k, v in res.params.relative_error(TRUE).items():
        assert abs(v) < 0.003, k
        # the reported uncertainty is honest: the error is within 4 sigma
        assert abs(getattr(res.params, k) - getattr(TRUE, k)) < 4 * res.std[k] + 1e-5, k


def test_calibration_rejects_unobservable_runs():
    t = np.arange(100) * 0.1
    wheels = WheelReadings(t, np.column_stack([t, t]))  # straight line only: track width unobservable
    gt = odometry_from_wheels(wheels, TRUE)
    with pytest.raises(CalibrationError, match="unobservable"):
        calibrate_wheels(wheels, gt, NOMINAL)
    late = Trajectory(gt.stamps + 1e3, gt.positions, gt.quaternions, name="late")
    with pytest.raises(CalibrationError, match="do not overlap"):
        calibrate_wheels(wheels, late, NOMINAL)


def test_umbmark_first_order_model_signs():
    # pure Type B (right wheel larger): both runs' x errors have the sign the model predicts
    # (a larger right wheel also over-turns each corner by a quarter of its error: alpha < 0)
    e, L = 0.001, 2.0
    p = NOMINAL.with_errors(right=e)
    end_cw = simulate_square(p, NOMINAL, L, "cw")
    end_ccw = simulate_square(p, NOMINAL, L, "ccw")
    beta = e * L / NOMINAL.track_width  # heading change over one leg, rad
    alpha = -0.5 * e * np.pi / 2  # the turn's error, rad (positive = under-turn)
    np.testing.assert_allclose(end_cw[:2], [-2 * L * (alpha + beta)] * 2, rtol=0.05)
    np.testing.assert_allclose(end_ccw[:2], [2 * L * (beta - alpha), -2 * L * (beta - alpha)], rtol=0.05)


def test_umbmark_recovers_correction_factors_and_cuts_error():
    rng = np.random.default_rng(7)
    side = 1.0
    cw, ccw = run_umbmark(TRUE, NOMINAL, side, 5, rng=rng, slip_std=0.002)
    res = umbmark(cw, ccw, side, NOMINAL)
    # Ed = D_R/D_L of the true robot
    assert res.Ed == pytest.approx(TRUE.wheel_radius_right / TRUE.wheel_radius_left, abs=3e-4)
    # Eb: the effective track factor (the mean-radius error shows up in the turns too)
    eb_true = TRUE.track_width / NOMINAL.track_width * NOMINAL.wheel_radius / TRUE.wheel_radius
    assert res.Eb == pytest.approx(eb_true, abs=2e-3)
    cw2, ccw2 = run_umbmark(TRUE, res.corrected, side, 5, rng=rng, slip_std=0.002)
    after = umbmark(cw2, ccw2, side, res.corrected)
    assert after.e_max_syst < res.e_max_syst / 10
    d = res.to_dict()
    assert d["e_max_syst_m"] == res.e_max_syst and set(d["corrected"]) >= {"track_width"}
