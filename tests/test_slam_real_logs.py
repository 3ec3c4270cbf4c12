"""The lidar SLAM pipeline on real CARMEN logs: its result must not hinge on rounding.

Which loop closures pass a fitness threshold can flip on the last bits of the
floating point (another BLAS kernel, ranges × (1 + 1e-12)); the pipeline must
close the same loops either way, so the score moves by less than 5 %.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from lego_slam.evaluation import read_relations, relations_error
from lego_slam.io import open_recording
from lego_slam.slam.pipeline import run_slam

#: ACES up to its first large loop (the robot back at the start after 870 s) and a bit more
N_SCANS = 4800


class _Perturbed:
    """A recording whose ranges are scaled by ``1 + eps`` (everything else delegated)."""

    def __init__(self, rec, eps: float) -> None:
        self._rec, self._eps = rec, eps

    def scan(self, topic=None):
        s = self._rec.scan(topic)
        return replace(s, ranges=s.ranges * (1.0 + self._eps))

    def __getattr__(self, name):
        return getattr(self._rec, name)


@pytest.mark.slow
def test_aces_score_survives_rounding(shared_data):
    rec = open_recording(shared_data("carmen/aces.clf.bz2"))
    rel = read_relations(shared_data("carmen/aces.relations"))
    scores = []
    for eps in (0.0, 1e-12):
        run = run_slam(_Perturbed(rec, eps), n_scans=N_SCANS)
        r = relations_error(run.trajectory, rel, allow_missing=True)
        assert r.n > 500  # the cut holds most relations, the long ones of the first loop among them
        scores.append(r.trans_mean)
    assert max(scores) < 0.05  # the loop is closed both times (the odometry alone is off by metres)
    assert abs(scores[0] - scores[1]) <= 0.05 * min(scores)
