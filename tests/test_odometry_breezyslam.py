"""Wheel odometry on a real encoder log: BreezySLAM's ``exp1.dat`` (Mines rover, Hokuyo URG-04LX).

Published geometry: wheel radius 77 mm, half axle 165 mm, 2000 encoder ticks
per cycle.  The original tools convert ticks to degrees as ``ticks*180/2000``
but then use ``r·(φ_L + φ_R)`` for the distance (no ½) and ``r/half_axle·(φ_R − φ_L)/1``
with a half-axle — the two factors of two cancel, so with the textbook
formulas the wheel turns once per **2000 ticks** (``ticks*360/2000``).

We check this against the laser, without scan matching: indoor walls are
mostly at right angles, so the dominant wall orientation in each scan
(the circular mean of 4·segment angle) turns by minus the robot's rotation
(mod 90°).  Over one-second windows the scans' heading change agrees with
odometry read as 2000 ticks/rev (ratio ≈ 0.94), and is about twice the
reading ``ticks*180/2000`` degrees with the textbook formulas.
"""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.io import open_recording
from lego_slam.odometry import (
    DiffDriveParams,
    WheelReadings,
    body_increments,
    integrate,
    odometry_from_wheels,
    wheel_increments,
    wheel_positions,
)

ROVER = DiffDriveParams(0.077, 0.077, 2 * 0.165, 2000)


@pytest.fixture(scope="module")
def exp1(request):
    rec = open_recording(request.getfixturevalue("shared_data")("breezyslam/exp1.dat"))
    joints, scans = rec.joints(), rec.scan()
    assert joints.units == "ticks"
    ranges = np.asarray(scans.ranges, dtype=float)
    ranges[~scans.valid()] = 0.0
    return joints.stamps, wheel_positions(joints), ranges, scans.angles


def _wall_orientation(ranges: np.ndarray, ang: np.ndarray) -> np.ndarray:
    """Dominant wall direction (rad, modulo 90°) of every scan, laser frame."""
    out = np.empty(len(ranges))
    for k, r in enumerate(ranges):
        m = (r > 0.1) & (r < 5.0)
        m[:70] = m[-70:] = False  # beams the original software ignores
        p = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        v = p[3:] - p[:-3]
        ok = m[3:] & m[:-3] & (np.linalg.norm(v, axis=1) < 0.15)
        w = np.linalg.norm(v[ok], axis=1)
        out[k] = np.angle(np.sum(w * np.exp(4j * np.arctan2(v[ok, 1], v[ok, 0])))) / 4
    return out


def test_exp1_ticks_per_revolution_agrees_with_the_laser(exp1):
    stamps, ticks, ranges, angles = exp1
    theta = integrate(*body_increments(wheel_increments(ticks, ROVER, units="ticks"), ROVER))[:, 2]
    psi = _wall_orientation(ranges, angles)
    win = 10  # scans, about one second
    d_scan = -np.angle(np.exp(4j * (psi[win:] - psi[:-win]))) / 4
    d_odo = theta[win:] - theta[:-win]
    turning = np.abs(d_odo) > np.radians(10)
    assert turning.sum() > 200
    ratio = np.median(d_scan[turning] / d_odo[turning])
    assert 0.85 < ratio < 1.1  # 2000 ticks per revolution
    # the literal "ticks*180/2000 degrees" reading would need a ratio near 2
    err = {s: np.median(np.abs(np.angle(np.exp(4j * (d_scan - s * d_odo))) / 4)[turning]) for s in (1.0, 0.5)}
    assert err[1.0] < np.radians(6) and err[0.5] > 2 * err[1.0]


def test_exp1_odometry_is_plausible(exp1):
    stamps, ticks, _, _ = exp1
    traj = odometry_from_wheels(WheelReadings(stamps, ticks, units="ticks"), ROVER, name="exp1 odometry")
    assert len(traj) == 756 and traj.duration == pytest.approx(74.62, abs=0.01)
    # 46 m in 75 s: a brisk indoor rover (0.62 m/s mean), never faster than 2 m/s
    assert traj.path_length == pytest.approx(45.96, abs=0.05)
    speed = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1) / np.diff(traj.stamps)
    assert 0.4 < speed.mean() < 0.9 and speed.max() < 2.0
    # the rover stays inside a building-sized box
    se2 = traj.se2
    assert np.ptp(se2[:, 0]) < 15 and np.ptp(se2[:, 1]) < 20
    # the log starts and ends with the rover standing still
    assert np.all(np.diff(ticks[:7], axis=0) == 0) and np.all(np.diff(ticks[-10:], axis=0) == 0)
