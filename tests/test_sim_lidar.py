"""The simulated Hokuyo URG: beam layout of the real bag, datasheet noise, no-returns, sweep motion."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.sim.lidar import URG_TIME_INCREMENT, cast_scan, simulate_scans
from lego_slam.sim.params import LidarParams
from lego_slam.sim.robot import DriveLog

WALL_X = np.array([[2.0, -50.0, 2.0, 50.0]])  # an infinite-looking wall at x = 2 m


def test_beam_layout_matches_the_real_urg_numbers():
    # ../shared/data/README.md: 681 beams over +-2.0862 rad, increment 0.00614, 0.02..5.6 m, 10 Hz
    p = LidarParams()
    assert p.n_beams == 681
    assert p.angles[0] == pytest.approx(-2.0862, abs=1e-4) and p.angle_max == pytest.approx(2.0862, abs=1e-4)
    assert p.angle_increment == pytest.approx(0.00614, abs=1e-5)
    assert (p.range_min, p.range_max, p.rate_hz) == (0.02, 5.6, 10.0)
    assert URG_TIME_INCREMENT * 1024 == pytest.approx(p.scan_time)


def test_beam_layout_matches_the_real_bag(shared_data):
    from lego_slam.io import open_recording

    bag = shared_data("rosbag1/laser_scan_matcher_demo.bag")
    real = open_recording(bag).scan()  # the real 2010 URG bag (broken index, read by the kit)
    p = LidarParams()
    assert real.n_beams == p.n_beams
    assert real.angle_min == pytest.approx(p.angle_min, abs=1e-6)
    assert real.angle_increment == pytest.approx(p.angle_increment, abs=1e-8)
    assert real.range_min == pytest.approx(p.range_min, abs=1e-6)
    assert real.range_max == pytest.approx(p.range_max, abs=1e-6)
    assert real.time_increment == pytest.approx(URG_TIME_INCREMENT, rel=1e-6)
    assert real.scan_time == pytest.approx(p.scan_time, rel=1e-6)
    assert np.median(np.diff(real.stamps)) == pytest.approx(1.0 / p.rate_hz, rel=0.05)


def test_exact_ranges_hit_the_wall():
    p = LidarParams()
    r = cast_scan(np.zeros(3), p, WALL_X, rng=None).astype(float)
    a = p.angles
    front = np.abs(a) < np.arccos(2.0 / p.range_max) - 1e-3
    np.testing.assert_allclose(r[front], 2.0 / np.cos(a[front]), rtol=1e-6)
    assert np.all(np.isinf(r[np.abs(a) > np.pi / 2]))  # nothing behind the laser


@pytest.mark.parametrize(("distance", "sigma"), [(0.6, 0.010), (2.0, 0.020), (4.0, 0.040)])
def test_range_noise_matches_the_datasheet(distance, sigma):
    # URG-04LX: +-10 mm up to 1 m, 1 % of the range beyond; static robot facing a wall
    p = LidarParams(random_dropout=0.0)
    wall = np.array([[distance, -50.0, distance, 50.0]])
    rng = np.random.default_rng(3)
    scans = np.array([cast_scan(np.zeros(3), p, wall, rng) for _ in range(300)], dtype=float)
    beams = np.abs(p.angles) < 0.05  # near-normal incidence
    r = scans[:, beams]
    r = r[np.isfinite(r)]
    true = (distance / np.cos(np.tile(p.angles[beams], 300)))[np.isfinite(scans[:, beams]).ravel()]
    err = r - true
    assert abs(err.mean()) < 0.003
    assert err.std() == pytest.approx(sigma, rel=0.12)
    assert np.allclose(np.round(r * 1000), r * 1000, atol=1e-3)  # whole millimetres


def test_no_returns_at_grazing_incidence_and_beyond_range():
    p = LidarParams(random_dropout=0.0)
    rng = np.random.default_rng(0)
    wall = np.array([[0.5, -50.0, 0.5, 50.0]])
    r = cast_scan(np.zeros(3), p, wall, rng)
    incidence = np.degrees(np.abs(p.angles))
    assert np.all(np.isfinite(r[incidence < p.grazing_dropout_deg]))
    assert np.isinf(r[(incidence > 86) & (incidence < 90)]).mean() > 0.8
    # beyond range_max: no return, written as +inf (REP 117) or as configured
    far = np.array([[7.0, -50.0, 7.0, 50.0]])
    assert np.all(np.isinf(cast_scan(np.zeros(3), p, far, rng)))
    assert np.all(np.isnan(cast_scan(np.zeros(3), LidarParams(no_return="nan"), far, rng)))
    assert np.all(cast_scan(np.zeros(3), LidarParams(no_return="zero"), far, rng) == 0.0)


def test_long_range_returns_drop_out_more_often():
    p = LidarParams(random_dropout=0.0, grazing_dropout_deg=89.0)
    rng = np.random.default_rng(1)

    def missing(d):
        wall = np.array([[d, -50.0, d, 50.0]])
        s = np.array([cast_scan(np.zeros(3), p, wall, rng) for _ in range(50)])
        return np.isinf(s[:, np.abs(p.angles) < 0.05]).mean()

    near, far = missing(2.0), missing(5.3)
    assert near == 0.0 and 0.1 < far < 0.5


def test_the_robot_moves_during_the_sweep():
    # turning at 1 rad/s: the last beam fires 66 ms after the first, the scan is skewed by ~0.066 rad
    p = LidarParams(mount=[0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    t = np.linspace(0.0, 1.0, 1001)
    log = DriveLog(
        t, np.column_stack([0 * t, 0 * t, t]), np.zeros((1001, 2)), np.zeros((1001, 2)), np.zeros((1001, 2))
    )
    square = np.array([[2.0, -2, 2, 2], [2, 2, -2, 2], [-2, 2, -2, -2], [-2, -2, 2, -2]])
    moving = simulate_scans(log, np.array([0.2]), p, square, rng=np.random.default_rng(0))[0].astype(float)
    static = cast_scan(np.array([0.0, 0.0, 0.2]), p, square, None).astype(float)
    first = slice(0, 20)
    last = slice(-20, None)
    assert np.nanmedian(np.abs(moving[first] - static[first])) < 0.03  # first beams: same pose
    # last beams fired at yaw 0.2 + 680 * 97.7 us: compare with a scan from that yaw
    late = cast_scan(np.array([0.0, 0.0, 0.2 + 680 * URG_TIME_INCREMENT]), p, square, None).astype(float)
    assert np.nanmedian(np.abs(moving[last] - late[last])) < 0.03
    assert np.nanmedian(np.abs(static[last] - late[last])) > 0.1


def test_mixed_pixels_at_depth_edges():
    # a pillar 1 m in front of a wall 3 m away: some beams at its edges return ranges in between
    p = LidarParams(random_dropout=0.0)
    segs = np.array(
        [[3.0, -50, 3.0, 50], [1.0, -0.1, 1.0, 0.1], [1.0, 0.1, 1.2, 0.1], [1.0, -0.1, 1.2, -0.1]]
    )
    rng = np.random.default_rng(0)
    exact = cast_scan(np.zeros(3), p, segs, None).astype(float)
    scans = np.array([cast_scan(np.zeros(3), p, segs, rng) for _ in range(200)], dtype=float)
    between = (scans > 1.1) & (scans < 2.9)
    with np.errstate(invalid="ignore"):
        edge = np.flatnonzero(np.isfinite(np.diff(exact)) & (np.abs(np.diff(exact)) > 1.0))
    edge_beams = np.unique(np.concatenate([edge, edge + 1]))
    assert len(edge_beams) == 4  # both sides of the pillar, a beam on the pillar and one on the wall
    assert between[:, edge_beams].mean() == pytest.approx(0.3, abs=0.07)
    others = np.setdiff1d(np.flatnonzero(np.abs(p.angles) < 0.5), edge_beams)
    assert not between[:, others].any()  # only at the edges
    clean = np.array(
        [cast_scan(np.zeros(3), LidarParams(mixed_pixel_prob=0.0), segs, rng) for _ in range(50)]
    )
    assert not ((clean > 1.1) & (clean < 2.9)).any()
