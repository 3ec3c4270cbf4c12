"""Odometry on the bundled simulated recording ``room_loop`` against its ground truth.

The simulator drives the EV3 with its *true* geometry (tyres 1 % smaller
than nominal, contact points 2.5 % further apart, 1 % wheel slip) while the
driver and the kit start from the nominal values; ``truth.yaml`` beside the
bag holds both.
"""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.core.errors import LegoSlamError
from lego_slam.evaluation import ate, drift
from lego_slam.odometry import DiffDriveParams, WheelReadings, odometry_from_joints
from lego_slam.odometry.calibration import calibrate_wheels
from lego_slam.odometry.gyro import GyroReadings, fuse_heading, imu_yaw


@pytest.fixture(scope="module")
def room_loop():
    try:
        bag = data.path("bags/room_loop")
    except LegoSlamError as exc:
        pytest.skip(f"bundled bag missing: {exc}")
    from lego_slam.io import open_recording

    rec = open_recording(bag)
    truth = bag / "truth.yaml"
    return {
        "joints": rec.joints(),
        "imu": rec.imu_stream(),
        "gt": rec.ground_truth,
        "true": DiffDriveParams.from_yaml(truth, which="true"),
        "nominal": DiffDriveParams.from_yaml(truth),
    }


@pytest.fixture(scope="module")
def calibrated(room_loop):
    j = room_loop["joints"]
    return calibrate_wheels(WheelReadings.from_joints(j), room_loop["gt"], room_loop["nominal"])


@pytest.mark.slow
def test_calibration_recovers_true_geometry(room_loop, calibrated):
    err = calibrated.params.relative_error(room_loop["true"])
    nominal_err = room_loop["nominal"].relative_error(room_loop["true"])
    for k in err:
        assert abs(err[k]) < 0.01, (k, err[k])
        assert abs(err[k]) < abs(nominal_err[k]) / 3, (k, err[k], nominal_err[k])


def test_calibrated_odometry_halves_ate(room_loop, calibrated):
    j, gt = room_loop["joints"], room_loop["gt"]
    nominal = ate(odometry_from_joints(j, room_loop["nominal"], name="nominal"), gt, align="se2")
    cal = ate(odometry_from_joints(j, calibrated.params, name="calibrated"), gt, align="se2")
    assert cal.rmse * 2 <= nominal.rmse, (cal.rmse, nominal.rmse)


def test_gyro_fusion_cuts_final_heading_error(room_loop, calibrated):
    j, gt, imu = room_loop["joints"], room_loop["gt"], room_loop["imu"]
    stamps, angle, rate = imu_yaw(imu)
    assert angle is not None  # the EV3 driver publishes the integrated angle
    wheels = odometry_from_joints(j, room_loop["nominal"])
    gyro = GyroReadings(stamps, angle=angle)
    fused = fuse_heading(WheelReadings.from_joints(j), room_loop["nominal"], gyro)
    e_wheels = abs(drift(wheels, gt).final_heading_error_deg)
    e_fused = abs(drift(fused.trajectory, gt).final_heading_error_deg)
    assert e_fused * 3 <= e_wheels, (e_fused, e_wheels)
    assert ate(fused.trajectory, gt, align="se2").rmse < ate(wheels, gt, align="se2").rmse / 3
    # the bias estimate lands near the simulator's (0.019..0.025 deg/s)
    assert abs(np.degrees(fused.bias[-1]) - 0.0215) < 0.02
