"""Gyro fusion: bias estimation at standstill, quantised angles, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.errors import RecordingError
from lego_slam.odometry import DiffDriveParams, WheelReadings
from lego_slam.odometry.gyro import GyroReadings, fuse_heading, gyro_angle_track, gyro_only_odometry

P = DiffDriveParams()
DEG = np.pi / 180


def _scenario(bias_deg_s=0.05, seed=0):
    """60 s standing, a 90 deg turn in place, 10 s straight, 30 s standing; wheels exact."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 110, 0.025)
    w = np.where((t >= 60) & (t < 62), (np.pi / 2) / 2.0, 0.0)
    v = np.where((t >= 62) & (t < 72), 0.1, 0.0)
    dt = 0.025
    b = P.track_width
    dl = (v - w * b / 2) * dt / P.wheel_radius
    dr = (v + w * b / 2) * dt / P.wheel_radius
    wheels = np.vstack([[0, 0], np.cumsum(np.column_stack([dl, dr]), 0)[:-1]])
    true_heading = np.concatenate([[0.0], np.cumsum(w * dt)[:-1]])
    tg = np.arange(0, 110, 0.01)
    rate = np.interp(tg, t, w) + bias_deg_s * DEG + rng.normal(0, 0.3 * DEG, len(tg))
    angle = np.round(np.cumsum(rate * 0.01) / DEG) * DEG  # whole degrees, like the EV3
    return WheelReadings(t, wheels), true_heading, tg, angle, rate


def test_standstill_estimates_the_bias_and_holds_the_heading():
    wheels, truth, tg, angle, _ = _scenario()
    t = wheels.stamps
    f = fuse_heading(wheels, P, GyroReadings(tg, angle=angle))
    raw = gyro_only_odometry(wheels, P, GyroReadings(tg, angle=angle))
    # the raw gyro drifts by bias x time (5.5 deg); the filter does not
    assert abs(np.degrees(raw.se2[-1, 2] - truth[-1])) > 4.0
    assert abs(np.degrees(f.heading[-1] - truth[-1])) < 0.5
    assert np.degrees(f.bias[-1]) == pytest.approx(0.05, abs=0.01)
    # the reported uncertainty shrinks at standstill and is honest
    assert f.bias_std[-1] < f.bias_std[0] / 2
    err = np.abs(np.interp(f.stamps, t, truth) - f.heading)
    assert np.all(err < 4 * f.heading_std + 0.6 * DEG)


def test_rate_input_and_angle_input_agree():
    wheels, _, tg, angle, rate = _scenario(seed=1)
    a = fuse_heading(wheels, P, GyroReadings(tg, angle=angle))
    r = fuse_heading(wheels, P, GyroReadings(tg, rate=rate))
    assert np.degrees(np.abs(a.heading - r.heading).max()) < 1.0
    # the rate integrates to the same track as the (unquantised) angle
    g = gyro_angle_track(tg, rate=rate)
    assert g[0] == 0.0 and np.degrees(abs(g[-1] - angle[-1])) < 1.0


def test_gyro_errors():
    wheels, _, tg, angle, _ = _scenario()
    late = GyroReadings(tg + 1e4, angle=angle)
    with pytest.raises(RecordingError, match="do not overlap"):
        fuse_heading(wheels, P, late)
    with pytest.raises(RecordingError, match="do not overlap"):
        gyro_only_odometry(wheels, P, late)
    with pytest.raises(RecordingError, match="neither an angle nor a rate"):
        gyro_angle_track(tg)


def test_room_spin_gyro_beats_wheels_and_calibration_refuses():
    """Bundled ``room_spin``: turning in place, the wheels' heading suffers the full track-width error."""
    from lego_slam.core import data
    from lego_slam.core.errors import CalibrationError, LegoSlamError
    from lego_slam.evaluation import drift
    from lego_slam.io import open_recording
    from lego_slam.odometry import odometry_from_joints
    from lego_slam.odometry.calibration import calibrate_wheels
    from lego_slam.odometry.gyro import imu_yaw

    try:
        bag = data.path("bags/room_spin")
    except LegoSlamError as exc:
        pytest.skip(f"bundled bag missing: {exc}")
    rec = open_recording(bag)
    j, gt = rec.joints(), rec.ground_truth
    nominal = DiffDriveParams.from_yaml(bag / "truth.yaml")
    stamps, angle, _ = imu_yaw(rec.imu_stream())
    fused = fuse_heading(WheelReadings.from_joints(j), nominal, GyroReadings(stamps, angle=angle))
    e_wheels = abs(drift(odometry_from_joints(j, nominal), gt).final_heading_error_deg)
    e_fused = abs(drift(fused.trajectory, gt).final_heading_error_deg)
    assert e_wheels > 5.0 and e_fused * 3 <= e_wheels
    # a spin in place holds no straight driving: the wheel radii cannot be calibrated from it
    with pytest.raises(CalibrationError, match="unobservable"):
        calibrate_wheels(WheelReadings.from_joints(j), gt, nominal)
