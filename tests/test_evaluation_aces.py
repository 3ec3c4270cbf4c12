"""The relations metric on the real ACES log (Kümmerle et al. 2009 relations).

Raw odometry — the pose fields of the log's FLASER lines — scored over all
1,279 relations gives about 0.55 m mean translational error; the published
scan-matching result (0.173 m) and SLAM results (0.04-0.06 m) are far lower,
which is the point of SLAM.
"""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.evaluation import Trajectory, read_relations, relations_error
from lego_slam.io import open_recording


@pytest.fixture(scope="module")
def aces(request):
    get = request.getfixturevalue("shared_data")
    log = get("carmen/aces.clf.bz2")
    rel = read_relations(get("carmen/aces.relations"))
    scans = open_recording(log).scan("FLASER")
    return Trajectory.from_se2(scans.stamps, scans.poses, name="ACES raw odometry"), rel


def test_aces_raw_odometry_relations_error(aces):
    traj, rel = aces
    assert len(traj) == 7374 and len(rel) == 1279
    r = relations_error(traj, rel)
    assert r.n == 1279 and r.n_missing == 0
    assert r.trans_mean == pytest.approx(0.55, abs=0.01)
    # far worse than scan matching alone (0.173 m, Kümmerle 2009): odometry drifts
    assert r.trans_mean > 3 * 0.173
    assert 1.0 < r.rot_mean_deg < 5.0


def test_aces_relation_stamps_are_scan_stamps(aces):
    # every relation stamp is exactly a FLASER ipc_timestamp (to the 6 printed decimals)
    traj, rel = aces
    t = np.concatenate([rel.t1, rel.t2])
    j = np.clip(np.searchsorted(traj.stamps, t), 1, len(traj) - 1)
    d = np.minimum(np.abs(traj.stamps[j] - t), np.abs(traj.stamps[j - 1] - t))
    assert d.max() < 1e-6


def test_aces_interpolation_agrees_with_exact_matching(aces):
    traj, rel = aces
    exact = relations_error(traj, rel)
    interp = relations_error(traj, rel, method="interpolate")
    assert interp.trans_mean == pytest.approx(exact.trans_mean, abs=1e-6)


def test_aces_wrong_frame_would_be_detected(aces):
    # expressing the estimated motion in the world frame instead of the frame of the
    # pose at t1 is a classic mistake; it inflates the error by half (0.84 m instead of 0.55 m)
    traj, rel = aces
    p = traj.se2
    i1 = np.searchsorted(traj.stamps, rel.t1 - 1e-7)
    i2 = np.searchsorted(traj.stamps, rel.t2 - 1e-7)
    world = np.linalg.norm((p[i2, :2] - p[i1, :2]) - rel.motion[:, :2], axis=1).mean()
    assert world > 1.4 * relations_error(traj, rel).trans_mean
