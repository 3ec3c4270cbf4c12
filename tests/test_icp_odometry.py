"""Lidar odometry over whole recordings: the bundled room_loop bag, the real demo bag, ACES."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from lego_slam.core import data
from lego_slam.core import geometry as geo
from lego_slam.core.errors import RecordingError
from lego_slam.icp.odometry import LidarOdometryConfig, lidar_odometry, odom_at, odometry_from_recording
from lego_slam.icp.synthetic import CORRIDOR_SEGMENTS, cast_rays, room_scan
from lego_slam.io.types import OdometryStream, ScanStream


def _synthetic_stream(poses: np.ndarray, n_beams: int = 360) -> ScanStream:
    """Range scans ray-cast in the synthetic room at known poses (laser = base)."""
    angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
    ranges = np.full((len(poses), n_beams), np.nan, dtype=np.float32)
    for k, p in enumerate(poses):
        pts = room_scan(p, angles=angles, range_max=np.inf)
        ranges[k] = np.hypot(pts[:, 0], pts[:, 1])  # every beam hits a wall in the closed room
    return ScanStream(
        stamps=0.1 * np.arange(len(poses)), ranges=ranges, angles=angles, range_min=0.05, range_max=20.0
    )


@pytest.mark.parametrize(
    ("mode", "flatness", "tol_m", "tol_rad"),
    [("scan2scan", 0.3, 0.012, 0.01), ("scan2scan", 0.01, 2e-3, 1e-3), ("scan2map", 0.3, 4e-3, 1.5e-3)],
)
def test_known_path_recovered_without_odometry(mode, flatness, tol_m, tol_rad):
    """A robot driving an arc (2 m, 45°) in the noise-free synthetic room, constant-velocity prior.

    The default normal test (flatness 0.3, meant for noisy scans) keeps some
    points near corners, whose normals bias scan-to-scan matching by ~0.2 mm
    per scan; a strict test removes most of it, and scan-to-map averages it out.
    """
    k = np.arange(40)
    truth = np.column_stack([-1.0 + 0.05 * k, -0.5 + 0.01 * k, 0.02 * k])
    scans = _synthetic_stream(truth)
    base = LidarOdometryConfig(mode=mode, max_range=np.inf, voxel=0.0)
    cfg = replace(base, icp=base.icp.with_(correspondence="nn", normal_k=7, normal_flatness=flatness))
    res = lidar_odometry(scans, config=cfg)
    est = geo.compose(truth[0], res.poses)  # the estimate starts at the origin
    assert not res.fallback.any()
    assert np.abs(est[:, :2] - truth[:, :2]).max() < tol_m
    assert np.abs(geo.wrap_angle(est[:, 2] - truth[:, 2])).max() < tol_rad


@pytest.mark.parametrize("mode", ["scan2scan", "scan2map"])
def test_an_empty_first_scan_does_not_become_the_map(mode):
    """A robot standing still whose first scan is all NaN (a lidar still spinning up)."""
    scans = _synthetic_stream(np.zeros((12, 3)))
    scans.ranges[0] = np.nan
    res = lidar_odometry(scans, config=LidarOdometryConfig(mode=mode, max_range=np.inf, voxel=0.0))
    assert res.fallback.tolist() == [False, True] + [False] * 10  # only the scan with nothing to match
    assert np.abs(res.poses).max() < 2e-3  # standing still (the default normals bias corners ~0.5 mm)


def test_wheel_prior_is_used_and_bad_registrations_fall_back():
    k = np.arange(10)
    truth = np.column_stack([0.05 * k, np.zeros(10), np.zeros(10)])
    scans = _synthetic_stream(truth)
    scans.ranges[5] = np.nan  # one blind scan: registration must fall back to the wheel prior
    res = lidar_odometry(
        scans, odom_poses=truth, config=LidarOdometryConfig(mode="scan2scan", max_range=np.inf)
    )
    # scan 5 has no points; scan 6 has no previous scan to match against
    assert np.flatnonzero(res.fallback).tolist() == [5, 6]
    assert "10 points" in res.reasons[5] and "previous scan" in res.reasons[6]
    np.testing.assert_allclose(res.poses, truth, atol=5e-3)
    with pytest.raises(RecordingError, match="at least 2"):
        lidar_odometry(_synthetic_stream(truth[:1]))
    with pytest.raises(RecordingError, match="no wheel odometry"):
        lidar_odometry(scans, config=LidarOdometryConfig(prior="odom"))


def test_a_wheel_jump_is_overruled_by_the_constant_velocity_start():
    """The wheels jump 0.7 m in one step (a late odometry sample, as in CSAIL's log): the second
    start registers the scan, and the correction is measured from that start — not from the
    wheels' guess, which would reject the good registration and fall back to the jump."""
    k = np.arange(12)
    truth = np.column_stack([-1.0 + 0.06 * k, -0.4 + 0.01 * k, 0.015 * k])
    scans = _synthetic_stream(truth)
    wheels = truth.copy()
    wheels[6:, 0] += 0.7  # every pose after the jump is off, so only step 6 disagrees
    base = LidarOdometryConfig(mode="scan2map", max_range=np.inf, voxel=0.0, max_correction=0.5)
    single = lidar_odometry(scans, odom_poses=wheels, config=base)
    multi = lidar_odometry(scans, odom_poses=wheels, config=replace(base, multi_start=True))
    assert single.fallback[6] and "exceeds" in single.reasons[6]  # one start: the jump is kept
    assert not multi.fallback.any()
    est = geo.compose(truth[0], geo.relative(multi.poses[0], multi.poses))
    np.testing.assert_allclose(est, truth, atol=5e-3)


def test_corridor_needs_the_wheel_prior():
    """In a featureless corridor every registration is degenerate: without remapping or a prior each
    scan falls back to the wheels; with either the scan fixes y and yaw and the wheels only x."""
    k = np.arange(15)
    truth = np.column_stack([0.1 * k, 0.2 + 0.01 * k, 0.01 * np.sin(k)])
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    full = np.empty((len(k), 360), dtype=np.float32)
    for i, p in enumerate(truth):
        dirs = np.column_stack([np.cos(angles + p[2]), np.sin(angles + p[2])])
        full[i] = cast_rays(CORRIDOR_SEGMENTS, p[:2], dirs)  # inf along the corridor: no return
    scans = ScanStream(stamps=0.1 * k, ranges=full, angles=angles, range_min=0.05, range_max=8.0)
    wheels = truth.copy()
    wheels[:, 1:] = truth[0, 1:]  # the wheels: straight ahead, no drift sideways or in heading
    base = LidarOdometryConfig(mode="scan2scan", voxel=0.0)
    no_remap = replace(base, icp=base.icp.with_(degeneracy_remap=False))
    without = lidar_odometry(scans, odom_poses=wheels, config=no_remap)
    assert without.fallback[1:].all() and "degenerate" in without.reasons[1]
    for cfg in (base, replace(no_remap, prior_sigma=(0.05, 0.2)), replace(base, prior_sigma=(0.05, 0.2))):
        res = lidar_odometry(scans, odom_poses=wheels, config=cfg)
        assert not res.fallback.any()
        np.testing.assert_allclose(res.poses[:, 1], truth[:, 1], atol=5e-3)  # sideways from the scan
        np.testing.assert_allclose(res.poses[:, 0], truth[:, 0], atol=5e-3)  # along: the wheels (exact)


def test_odom_at_interpolates_yaw_across_the_wrap():
    odom = OdometryStream(
        stamps=np.array([0.0, 1.0]),
        poses=np.array([[0.0, 0.0, np.pi - 0.1], [1.0, 2.0, -np.pi + 0.1]]),
        velocities=np.zeros((2, 3)),
    )
    p = odom_at(odom, [0.5, 2.0])
    np.testing.assert_allclose(p[0], [0.5, 1.0, -np.pi], atol=1e-12)
    np.testing.assert_allclose(p[1], [1.0, 2.0, -np.pi + 0.1], atol=1e-12)  # held after the end


def _simple_ate(est: np.ndarray, ref: np.ndarray) -> float:
    """RMSE of positions after the best SE(2) alignment (Umeyama, no scale)."""
    a, b = est[:, :2], ref[:, :2]
    ma, mb = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((b - mb).T @ (a - ma))
    R = U @ np.diag([1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return float(np.sqrt(np.mean(np.sum((b - (a - ma) @ R.T - mb) ** 2, axis=1))))


@pytest.fixture(scope="module")
def room_loop():
    from lego_slam.io import open_recording

    return open_recording(data.path("bags/room_loop"))


@pytest.mark.slow
def test_room_loop_ate_a_third_of_wheel_odometry(room_loop):
    from lego_slam.core.trajectory import Trajectory
    from lego_slam.evaluation import ate

    gt = room_loop.ground_truth
    assert gt is not None
    odom = room_loop.odom()
    wheel = Trajectory.from_se2(odom.stamps, odom.poses, name="wheel odometry")
    res = odometry_from_recording(room_loop)
    assert not res.fallback.any()
    ate_icp = ate(res.trajectory, gt, align="se2").translation.rmse
    ate_wheel = ate(wheel, gt, align="se2").translation.rmse
    assert ate_icp <= ate_wheel / 3, (ate_icp, ate_wheel)
    assert ate_icp < 0.06
    # cross-check the evaluation module with a plain SE(2)-aligned ATE on the scan stamps
    ref = gt.interpolate(np.clip(res.trajectory.stamps, gt.stamps[0], gt.stamps[-1])).se2
    assert abs(_simple_ate(res.poses, ref) - ate_icp) < 0.01
    # the online wheel calibration against the simulator's truth: radii ~1 % below nominal, track wider
    truth = yaml.safe_load(data.path("bags/room_loop/truth.yaml").read_text())
    t, nominal = truth["true"], truth["nominal"]
    scale = (t["wheel_radius_left"] + t["wheel_radius_right"]) / 2 / nominal["wheel_radius"]
    rotation = scale * nominal["track_width"] / t["track_width"]
    ws = res.wheel_scale
    assert ws.n_translation >= 15 and ws.n_rotation >= 10
    # the lidar odometry's own 0.3 m segments err by some tenths of a percent here: 1.5 % bounds
    assert abs(ws.scale - scale) < 0.015 and abs(ws.rotation_scale - rotation) < 0.015, ws
    assert ws.rotation_scale < 0.98  # the wider track is seen: the wheels over-report the turns
    assert res.trajectory.meta["wheel_scale"]["scale"] == ws.scale


@pytest.mark.slow
def test_demo_bag_without_odometry(shared_data):
    """The real ROS 1 bag has no odometry and no TF: constant-velocity prior, laser frame."""
    from lego_slam.io import open_recording

    rec = open_recording(shared_data("rosbag1/laser_scan_matcher_demo.bag"))
    res = odometry_from_recording(rec, config=LidarOdometryConfig(mode="scan2map"))
    assert len(res.poses) == 360 and res.fallback.sum() == 0
    assert np.nanmedian(res.rmse) < 0.03  # centimetre-level residuals on every registration
    # scan-to-scan and scan-to-map agree on where the robot went (no ground truth in this bag)
    s2s = odometry_from_recording(rec, config=LidarOdometryConfig(mode="scan2scan"))
    gap = np.hypot(*(res.poses[:, :2] - s2s.poses[:, :2]).T)
    assert res.trajectory.path_length > 1.0
    assert gap.max() < 0.1 * res.trajectory.path_length


@pytest.mark.slow
def test_aces_relations_scan_matching_only(shared_data):
    """ACES (real, CARMEN): scan matching with the FLASER odometry as prior, scored by the relations metric."""
    from lego_slam.core.trajectory import Trajectory
    from lego_slam.evaluation import read_relations, relations_error
    from lego_slam.io import open_recording

    rec = open_recording(shared_data("carmen/aces.clf.bz2"))
    rel = read_relations(shared_data("carmen/aces.relations"))
    scans = rec.scan("FLASER")
    res = odometry_from_recording(rec, config=ACES_CONFIG)
    est = relations_error(res.trajectory, rel)
    raw = relations_error(Trajectory.from_se2(scans.stamps, scans.poses, name="raw odometry"), rel)
    assert est.n == len(rel) == 1279
    assert raw.trans_mean > 0.5  # published: raw odometry about 0.55 m
    assert est.trans_mean < ACES_LIMIT, est.trans_mean
    assert est.trans_mean < raw.trans_mean / 3


ACES_CONFIG = LidarOdometryConfig.preset("carmen")  # see its docstring for how sensitive this log is
ACES_LIMIT = 0.10  # the goal; Kümmerle et al. 2009 report 0.173 m for scan matching
