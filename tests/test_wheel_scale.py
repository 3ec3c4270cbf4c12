"""Wheel self-calibration: wheel scale and rotation scale from lidar odometry, and their use as the prior."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.icp.odometry import LidarOdometryConfig, lidar_odometry
from lego_slam.icp.synthetic import CORRIDOR_SEGMENTS, ROOM_SEGMENTS, scan_ranges
from lego_slam.io.types import ScanStream
from lego_slam.odometry import WheelScale, WheelScaleEstimator, fit_scale


def test_fit_scale_leaves_out_outliers():
    wheel = np.full(12, 0.3)
    lidar = 0.99 * wheel
    lidar[3] = 0.1  # a failed registration
    s, n = fit_scale(wheel, lidar)
    assert s == pytest.approx(0.99) and n == 11
    assert math.isnan(fit_scale([], [])[0])


def test_estimator_uses_only_segments_with_enough_motion():
    est = WheelScaleEstimator(min_translation=0.1, min_rotation=0.1)
    est.add([0.05, 0.0, 0.0], [0.01, 0.0, 0.0])  # too short for either fit
    assert len(est) == 0 and math.isnan(est.estimate().scale)
    for _ in range(5):
        est.add([0.2, 0.0, 0.05], [0.204, 0.0, 0.05])  # translation only
        est.add([0.0, 0.0, 0.4], [0.0, 0.0, 0.38])  # a spin: rotation only
    ws = est.estimate()
    assert ws.scale == pytest.approx(1.02) and ws.rotation_scale == pytest.approx(0.95)
    assert (ws.n_translation, ws.n_rotation) == (5, 5)
    assert ws.track_width_factor == pytest.approx(1.02 / 0.95)
    np.testing.assert_allclose(ws.correct([0.1, 0.2, 0.3]), [0.102, 0.204, 0.285])
    np.testing.assert_allclose(WheelScale().correct([0.1, 0.2, 0.3]), [0.1, 0.2, 0.3])  # nothing known yet


def _box(x: float, y: float, w: float, h: float) -> np.ndarray:
    c = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
    return np.array([[*c[i], *c[(i + 1) % 4]] for i in range(4)])


#: the corridor with a few boxes along its first stretch: well constrained there, featureless beyond
_FEATURED_CORRIDOR = np.vstack(
    [
        CORRIDOR_SEGMENTS,
        _box(-15.0, 0.7, 0.4, 0.3),
        _box(-12.5, -1.0, 0.3, 0.25),
        _box(-10.2, 0.8, 0.6, 0.2),
        _box(-8.0, -1.0, 0.2, 0.4),
    ]
)


@pytest.mark.slow
def test_calibrated_wheels_carry_the_scale_through_a_featureless_stretch():
    """24 m: boxes for the first ~10 m, then bare walls; the wheel radius is 1 % off (wheels read 1 % long).

    Along the bare stretch the wheels decide the motion: uncalibrated the run is too long by a good part
    of the wheel error, calibrated in the boxed stretch it keeps its length within 0.2 %.
    """
    rng = np.random.default_rng(3)
    k = np.arange(480)
    truth = np.column_stack([-13 + 0.05 * k, 0.15 * np.sin(k / 25), 0.05 * np.sin(k / 18)])
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    ranges = np.array([scan_ranges(_FEATURED_CORRIDOR, p, angles, 0.005, rng) for p in truth], np.float32)
    scans = ScanStream(stamps=0.1 * k, ranges=ranges, angles=angles, range_min=0.05, range_max=8.0)
    wheels = [truth[0]]
    for i in range(len(k) - 1):
        wheels.append(geo.compose(wheels[-1], geo.relative(truth[i], truth[i + 1]) * [1.01, 1.01, 1.0]))
    wheels = np.array(wheels)
    length = np.sum(np.hypot(*np.diff(truth[:, :2], axis=0).T))
    errors = {}
    for on in (False, True):
        cfg = replace(LidarOdometryConfig(), wheel_calibration=on)
        res = lidar_odometry(scans, odom_poses=wheels, config=cfg)
        assert abs(res.wheel_scale.scale - 1 / 1.01) < 3e-3  # lidar over wheels: 1/1.01
        assert res.wheel_scale.n_translation >= 20 and res.wheel_scale.n_rotation == 0  # no turns
        errors[on] = np.sum(np.hypot(*np.diff(res.poses[:, :2], axis=0).T)) / length - 1
    assert errors[False] > 0.003 and abs(errors[True]) < 0.002, errors


def test_nothing_is_estimated_without_wheels():
    k = np.arange(20)
    truth = np.column_stack([-1.0 + 0.05 * k, -0.5 + 0.01 * k, 0.01 * k])
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    ranges = np.array([scan_ranges(ROOM_SEGMENTS, p, angles) for p in truth], np.float32)
    scans = ScanStream(stamps=0.1 * k, ranges=ranges, angles=angles, range_min=0.05, range_max=8.0)
    ws = lidar_odometry(scans).wheel_scale
    assert math.isnan(ws.scale) and math.isnan(ws.rotation_scale) and len(ws.to_dict()) == 5
    with_wheels = lidar_odometry(scans, odom_poses=truth).wheel_scale
    assert with_wheels.n_translation >= 2 and abs(with_wheels.scale - 1.0) < 0.01
