"""BreezySLAM .dat: the real exp1.dat and the layout claims of the data README."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.errors import RecordingError
from lego_slam.io import open_recording


def test_exp1_scans_and_encoders(shared_data):
    path = shared_data("breezyslam/exp1.dat")
    rec = open_recording(path)
    assert rec.format == "breezyslam"
    s = rec.scan()
    assert s.topic == "/scan" and s.ranges.shape == (756, 682) and s.ranges.dtype == np.float32
    # 240 degrees, counter-clockwise, symmetric
    assert np.degrees(s.angle_min) == pytest.approx(-120) and np.degrees(s.angle_max) == pytest.approx(120)
    assert np.degrees(s.angle_increment) == pytest.approx(240 / 681)
    # mm -> m, zeros kept (no return) but masked
    raw = np.loadtxt(path)
    np.testing.assert_allclose(s.ranges, raw[:, 24:706] / 1000, rtol=1e-6)
    assert (s.ranges == 0).any() and not s.valid()[s.ranges == 0].any()
    assert 0 < s.ranges.max() <= s.range_max
    assert s.metadata["ignored_edge_beams"] == 70
    # stamps: microseconds -> seconds, about 10 Hz
    np.testing.assert_allclose(s.stamps, raw[:, 0] * 1e-6)
    assert np.all(np.diff(s.stamps) > 0)
    assert np.mean(np.diff(s.stamps)) == pytest.approx(0.1, abs=0.005)
    j = rec.joints()
    assert j.units == "ticks" and j.names == ["left_wheel_joint", "right_wheel_joint"]
    np.testing.assert_array_equal(j.positions, raw[:, 2:4])
    assert rec.metadata["robot"]["ticks_per_cycle"] == 2000
    # the laser sits 145 mm ahead of the axle
    np.testing.assert_allclose(rec.tf.lookup("base_link", "laser")[:3, 3], [0.145, 0.0, 0.0])


def test_exp1_readme_claims(shared_data):
    """The data README's layout claims, checked against the data itself."""
    raw = np.loadtxt(shared_data("breezyslam/exp1.dat"))
    assert raw.shape == (756, 707)
    ranges = raw[:, 24:706]
    # ranges are millimetres up to the URG-04LX's 5.6 m; values 1..19 are the sensor's error codes
    # (no valid echo), masked by range_min = 0.02 m; the last field is not a range
    pos = ranges[ranges > 0]
    assert ranges.max() <= 5600
    assert set(np.unique(pos[pos < 20])) <= set(range(1, 20)) and pos[pos >= 20].min() >= 200
    assert set(np.unique(raw[:, 706])) <= set(range(10))
    # the 70 edge beams on each side are mostly "no return": why the original software ignores them
    zero = ranges == 0
    assert zero[:, :70].mean() > 0.9 and zero[:, -70:].mean() > 0.75 and zero[:, 70:-70].mean() < 0.5
    # the encoders count up as the rover drives forward, by a few hundred ticks a scan
    d = np.diff(raw[:, 2:4], axis=0)
    assert (d.sum(axis=0) > 1.5e5).all() and np.median(np.abs(d)) == pytest.approx(225, abs=30)


def test_bad_breezyslam_file(tmp_path):
    bad = tmp_path / "short.dat"
    bad.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(RecordingError, match=r"short\.dat: not a BreezySLAM log"):
        open_recording(bad)
    line = " ".join(["100"] * 707)
    mixed = tmp_path / "mixed.dat"
    mixed.write_text(line + "\n" + "1 2 3\n" + line.replace("100", "200", 1) + "\n")
    rec = open_recording(mixed)
    assert len(rec.scan()) == 2 and any("707 fields" in w for w in rec.warnings)
