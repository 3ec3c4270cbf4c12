"""Degenerate scan matching: a featureless corridor, solution remapping, and the wheel prior along it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.icp import ICPConfig, icp
from lego_slam.icp.odometry import LidarOdometryConfig, lidar_odometry
from lego_slam.icp.steps import remap_degenerate, spread_scale
from lego_slam.icp.synthetic import CORRIDOR_SEGMENTS, corridor_scan, room_scan, scan_ranges
from lego_slam.io.types import ScanStream


def test_remapping_drops_only_the_unconstrained_direction():
    p = np.column_stack([np.linspace(-3, 3, 50), np.r_[np.full(25, -1.0), np.full(25, 1.0)]])
    S = spread_scale(p, p.mean(0))
    # a corridor along x: all information in y and yaw, a gradient in every direction
    H = np.array([[1e-6, 0.0, 0.0], [0.0, 50.0, 3.0], [0.0, 3.0, 80.0]])
    g = np.array([0.5, -1.0, 0.3])
    H2, g2, step = remap_degenerate(H, g, S, 2e-3)
    assert step is not None and abs(step[0]) < 1e-12  # no step along the corridor
    np.testing.assert_allclose(
        H2[1:, 1:] @ step[1:], -g2[1:], atol=1e-9
    )  # the rest solves the scan's equations
    np.testing.assert_allclose(g2[1:], g[1:], atol=1e-9)
    well = np.diag([40.0, 50.0, 80.0])
    same = remap_degenerate(well, g, S, 2e-3)
    assert same[0] is well and same[1] is g and same[2] is None


def test_result_reports_the_degenerate_direction_and_keeps_the_guess_along_it():
    a = corridor_scan([0.0, 0.0, 0.0])
    b = corridor_scan([0.4, 0.05, 0.02])  # truth: 0.4 m along, 5 cm across, 0.02 rad
    guess = [0.37, 0.0, 0.0]  # the wheels: 3 cm short, no sideways motion, no turn
    res = icp(b, a, guess, ICPConfig(method="p2l"))
    assert res.degenerate and res.remapped and not res.ok
    assert res.degenerate_directions.shape == (3, 1)
    np.testing.assert_allclose(np.abs(res.degenerate_directions[:, 0]), [1.0, 0.0, 0.0], atol=1e-6)
    assert np.all(np.diff(res.eigenvalues) >= 0) and res.eigenvalues[0] < 1e-6 * res.eigenvalues[-1]
    # along the corridor: the guess (up to the turn of the updates about the matched points' centre)
    assert abs(res.dx - 0.37) < 2e-3
    assert abs(res.dy - 0.05) < 2e-3 and abs(res.yaw - 0.02) < 2e-3  # across and heading: the scan
    off = icp(b, a, guess, ICPConfig(method="p2l", degeneracy_remap=False))
    assert off.degenerate and not off.remapped
    room = icp(room_scan([0.2, 0.1, 0.05]), room_scan([0.0, 0.0, 0.0]))
    assert not room.degenerate and not room.remapped and room.degenerate_directions.shape == (3, 0)


def test_remapping_leaves_well_constrained_registrations_unchanged():
    rng = np.random.default_rng(4)
    target = room_scan([0.0, 0.0, 0.0], noise=0.01, rng=rng)
    for pose in ([0.2, 0.1, 0.05], [-0.3, 0.2, -0.1], [0.5, -0.4, 0.3]):
        src = room_scan(pose, noise=0.01, rng=rng)
        on = icp(src, target, config=ICPConfig(method="p2l", normal_k=15))
        off = icp(src, target, config=ICPConfig(method="p2l", normal_k=15, degeneracy_remap=False))
        assert not on.degenerate
        np.testing.assert_array_equal(on.T, off.T)
        assert on.iterations == off.iterations


def _corridor_drive(n: int, seed: int):
    """Noisy scans of a robot weaving along the featureless corridor, and wheels 0.5 % noisy per step."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    truth = np.column_stack([-8 + 0.05 * k, 0.1 * np.sin(k / 40), 0.02 * np.sin(k / 30)])
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    ranges = np.array([scan_ranges(CORRIDOR_SEGMENTS, p, angles, 0.01, rng) for p in truth], np.float32)
    scans = ScanStream(stamps=0.1 * k, ranges=ranges, angles=angles, range_min=0.05, range_max=8.0)
    wheels = [truth[0]]
    for i in range(n - 1):
        step = geo.relative(truth[i], truth[i + 1]) * (1 + rng.normal(0, 0.005))
        wheels.append(geo.compose(wheels[-1], step))
    return truth, scans, np.array(wheels)


def _length(poses: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(poses[:, :2], axis=0).T)))


@pytest.mark.slow
def test_corridor_keeps_its_length_along_the_wheel_prior():
    """10 m along two parallel walls: with a Gaussian wheel prior alone, noisy normals let ICP shrink the
    corridor; remapping keeps the wheels' length along it and the scan's position across it."""
    truth, scans, wheels = _corridor_drive(200, seed=1)
    base = replace(LidarOdometryConfig(), prior_sigma=(0.05, 0.2))
    drift = replace(base, icp=base.icp.with_(degeneracy_remap=False))
    length = _length(truth)
    for cfg, fixed in ((drift, False), (base, True), (LidarOdometryConfig(), True)):
        res = lidar_odometry(scans, odom_poses=wheels, config=cfg)
        err = abs(_length(res.poses) - length) / length
        assert not res.fallback.any()
        assert (err < 0.005) == fixed, (fixed, err)
        if fixed:
            assert np.abs(res.poses[:, 1] - truth[:, 1]).max() < 0.01  # across: the scan, not the wheels
