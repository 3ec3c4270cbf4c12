"""CARMEN logs: the real Intel and ACES logs, and small written logs for every record type."""

from __future__ import annotations

import bz2
import gzip

import numpy as np
import pytest

from lego_slam.core.errors import RecordingError
from lego_slam.io import open_recording


@pytest.mark.slow
def test_intel_log_counts_layout(shared_data):
    rec = open_recording(shared_data("carmen/intel.clf.bz2"))
    assert rec.format == "carmen" and rec.storage is None
    scans = rec.scan()
    assert scans.topic == "FLASER"
    assert scans.ranges.shape == (13631, 180) and scans.ranges.dtype == np.float32
    assert len(rec.odom()) == 26915
    # 180 beams, 1 degree apart, first at -90 degrees
    np.testing.assert_allclose(np.degrees(scans.angles), np.arange(-90.0, 90.0), atol=1e-9)
    # the no-return value 81.83 m is masked, ordinary returns are not
    assert scans.metadata["no_return_value"] == pytest.approx(81.83, abs=1e-4)
    v = scans.valid()
    assert not v[scans.ranges >= 81.82].any()
    assert 0.9 < v.mean() < 1.0
    assert scans.poses.shape == (13631, 3) and scans.odom_poses.shape == (13631, 3)
    assert {t.name: t.count for t in rec.topics} == {"FLASER": 13631, "ODOM": 26915, "PARAM": 2}
    # PARAM robot_frontlaser_offset 0.0: the laser frame coincides with base_link
    np.testing.assert_allclose(rec.tf.lookup("base_link", "laser"), np.eye(4))


def test_aces_stamps_match_relations(shared_data):
    rec = open_recording(shared_data("carmen/aces.clf.bz2"))
    scans = rec.scan("FLASER")
    assert len(scans) == 7374 and scans.n_beams == 180
    assert len(rec.odom("ODOM")) == 7375
    rel = np.loadtxt(shared_data("carmen/aces.relations"))
    assert rel.shape == (1279, 8)
    # every relation's t1 and t2 is exactly the ipc_timestamp of one FLASER line
    assert np.isin(rel[:, 0], scans.stamps).all()
    assert np.isin(rel[:, 1], scans.stamps).all()
    assert len(np.unique(scans.stamps)) == len(scans)
    # ACES saturates at 50 m: masked as no return
    assert scans.metadata["no_return_value"] == pytest.approx(50.0)
    assert rec.duration == pytest.approx(rec.end - rec.start) and rec.duration > 1000


def test_intel_corrected_has_poses(shared_data):
    rec = open_recording(shared_data("carmen/intel-corrected.log.gz"))
    scans = rec.scan()
    assert scans.ranges.shape == (910, 180)
    assert scans.poses.shape == (910, 3)
    assert 0 <= scans.stamps.min() and scans.stamps.max() < 2700
    # corrected poses move: total path several hundred metres
    steps = np.linalg.norm(np.diff(scans.poses[:, :2], axis=0), axis=1)
    assert steps.sum() > 100
    assert any("NEFF" in w for w in rec.warnings)


def _flaser(n, ranges, pose, stamp, name="FLASER"):
    r = " ".join(f"{x:.2f}" for x in ranges)
    p = " ".join(f"{x:.6f}" for x in pose)
    return f"{name} {n} {r} {p} {p} {stamp:.6f} nohost {stamp - 100:.6f}"


def _log_text(n=8, k=5):
    lines = ["# a small log", "PARAM robot_frontlaser_offset 0.0 nohost 0"]
    for i in range(k):
        lines.append(f"ODOM {0.1 * i:.6f} 0.000000 {0.01 * i:.6f} 0.5 0.1 0.0 {100 + i:.6f} nohost {i:.6f}")
        lines.append(_flaser(n, np.linspace(1, 2, n) + i, [0.1 * i, 0.0, 0.01 * i], 100.05 + i))
        lines.append(_flaser(n, np.linspace(3, 4, n), [0.1 * i, 0.0, 0.01 * i], 100.06 + i, name="RLASER"))
    lines.append("TRUEPOS 0 0 0 0 0 0 1 nohost 1")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("suffix", [".clf", ".clf.gz", ".log.bz2"])
def test_written_log_plain_and_compressed(tmp_path, suffix):
    text = _log_text()
    path = tmp_path / f"small{suffix}"
    data = text.encode()
    if suffix.endswith(".gz"):
        data = gzip.compress(data)
    elif suffix.endswith(".bz2"):
        data = bz2.compress(data)
    path.write_bytes(data)
    rec = open_recording(path)
    s = rec.scan()  # FLASER is primary among FLASER/RLASER
    assert s.topic == "FLASER" and s.ranges.shape == (5, 8)
    np.testing.assert_allclose(s.ranges[2], np.linspace(1, 2, 8) + 2, atol=0.006)
    np.testing.assert_allclose(s.stamps, 100.05 + np.arange(5))
    np.testing.assert_allclose(s.poses[:, 0], 0.1 * np.arange(5))
    np.testing.assert_allclose(s.angles, -np.pi / 2 + np.arange(8) * np.pi / 8)
    assert rec.scan("RLASER").ranges.shape == (5, 8)
    o = rec.odom()
    np.testing.assert_allclose(o.poses[:, 2], 0.01 * np.arange(5))
    np.testing.assert_allclose(o.velocities[:, [0, 2]], [[0.5, 0.1]] * 5)
    assert rec.metadata["params"] == {"robot_frontlaser_offset": "0.0"}
    assert any("TRUEPOS" in w for w in rec.warnings)
    assert rec.start == pytest.approx(100.0) and rec.end == pytest.approx(104.06)


def test_robotlaser1(tmp_path):
    n = 4
    line = (
        "ROBOTLASER1 0 -1.0 2.0 0.5 30.0 0.01 0 "
        f"{n} 1.0 2.0 0.0 4.0 0 "
        "0.1 0.2 0.3 1.1 1.2 1.3 0.0 0.0 0.5 0.5 0.0 55.5 host 1.0"
    )
    path = tmp_path / "rl.clf"
    path.write_text(line + "\n" + line.replace("55.5", "56.5") + "\n")
    s = open_recording(path).scan()
    assert s.topic == "ROBOTLASER1"
    np.testing.assert_allclose(s.angles, [-1.0, -0.5, 0.0, 0.5])
    assert s.range_max == 30.0
    np.testing.assert_allclose(s.stamps, [55.5, 56.5])
    np.testing.assert_allclose(s.poses[0], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(s.odom_poses[0], [1.1, 1.2, 1.3])
    assert s.valid()[0].tolist() == [True, True, False, True]


def test_malformed_lines_are_skipped_with_a_warning(tmp_path):
    text = _log_text(k=4)
    text += "FLASER 8 1.0 2.0 3.0\n"  # truncated last line
    path = tmp_path / "trunc.log"
    path.write_text(text)
    rec = open_recording(path)
    assert len(rec.scan()) == 4
    assert any("malformed" in w and "FLASER" in w for w in rec.warnings)


def test_not_a_carmen_log(tmp_path):
    path = tmp_path / "notes.log"
    path.write_text("hello world\nthis is not a log\n")
    with pytest.raises(RecordingError, match=r"notes\.log.*not a CARMEN log"):
        open_recording(path)


def test_corrupt_compressed_log(tmp_path):
    path = tmp_path / "broken.clf.bz2"
    path.write_bytes(bz2.compress(_log_text().encode())[:60])
    with pytest.raises(RecordingError, match=r"broken\.clf\.bz2.*decompress"):
        open_recording(path)


def test_beam_layout_agrees_with_corrected_poses(shared_data):
    """With the GMapping-corrected poses, consecutive scans overlap best with beam 0 at -90 degrees."""
    from scipy.spatial import cKDTree

    s = open_recording(shared_data("carmen/intel-corrected.log.gz")).scan()
    valid = s.valid() & (s.ranges < 20)

    def world(i, offset_deg):
        a = s.angles[valid[i]] + np.radians(offset_deg) + s.poses[i, 2]
        r = s.ranges[i, valid[i]]
        return np.column_stack([s.poses[i, 0] + r * np.cos(a), s.poses[i, 1] + r * np.sin(a)])

    def misfit(offset_deg):
        pairs = range(0, len(s) - 1, 4)
        return np.mean(
            [np.median(cKDTree(world(i, offset_deg)).query(world(i + 1, offset_deg))[0]) for i in pairs]
        )

    m0, centred, other = misfit(0.0), misfit(0.5), misfit(-0.5)
    assert m0 < centred and m0 < other


def test_format_found_from_content(tmp_path):
    """A log without the usual suffix (or xz-compressed) is still recognised as CARMEN."""
    import lzma

    from lego_slam.io import detect_format

    plain = tmp_path / "intel_run3"
    plain.write_text(_log_text())
    xz = tmp_path / "run.clf.xz"
    xz.write_bytes(lzma.compress(_log_text().encode()))
    for p in (plain, xz):
        assert detect_format(p) == "carmen"
        assert open_recording(p).scan().ranges.shape == (5, 8)


def _robotlaser_line(n: int, start_deg: float, step_deg: float, stamp: float, max_range: float = 30.0) -> str:
    """A ROBOTLASER1 line whose beam ``i`` reads ``1 + angle/100`` (angle in degrees): its angle is checkable."""
    ranges = " ".join(f"{1.0 + (start_deg + i * step_deg) / 100:.6f}" for i in range(n))
    return (
        f"ROBOTLASER1 0 {np.radians(start_deg):.12f} {np.radians(n * step_deg):.12f} "
        f"{np.radians(step_deg):.12f} {max_range} 0.01 0 {n} {ranges} 0 "
        f"0.1 0.2 0.3 1.1 1.2 1.3 0.0 0.0 0.5 0.5 0.0 {stamp} host {stamp}"
    )


def test_robotlaser1_alternating_layouts_keep_every_scan(tmp_path):
    """A log alternating 180- and 181-beam lines (1° apart, both from -90°): no scan and no beam lost."""
    lines = [_robotlaser_line(180 + k % 2, -90.0, 1.0, 10.0 + k) for k in range(8)]
    path = tmp_path / "alt.clf"
    path.write_text("\n".join(lines) + "\n")
    rec = open_recording(path)
    s = rec.scan("ROBOTLASER1")
    assert s.ranges.shape == (8, 181)
    np.testing.assert_allclose(np.degrees(s.angles), np.arange(-90.0, 91.0), atol=1e-6)
    np.testing.assert_allclose(s.stamps, 10.0 + np.arange(8))
    # every beam sits at its own angle; the 180-beam lines have no +90° beam
    expect = 1.0 + np.degrees(s.angles) / 100
    np.testing.assert_allclose(s.ranges[1], expect, atol=1e-5)
    np.testing.assert_allclose(s.ranges[0, :180], expect[:180], atol=1e-5)
    assert np.isnan(s.ranges[::2, 180]).all() and not np.isnan(s.ranges[1::2]).any()
    assert s.metadata["layout"].tolist() == [0, 1] * 4
    assert [lay["n_beams"] for lay in s.metadata["layouts"]] == [180, 181]
    warning = [w for w in rec.warnings if "ROBOTLASER1" in w]
    assert len(warning) == 1 and "2 beam layouts" in warning[0] and "4 lines of 180 beams" in warning[0]


def test_robotlaser1_layouts_off_the_lattice_map_where_angles_coincide(tmp_path):
    """181 beams at 1° (most lines) and 361 at 0.5°: the finer lines keep the beams at whole degrees."""
    lines = [_robotlaser_line(181, -90.0, 1.0, 1.0 + k) for k in range(3)]
    lines += [_robotlaser_line(361, -90.0, 0.5, 5.0 + k, max_range=20.0) for k in range(2)]
    path = tmp_path / "mixed.clf"
    path.write_text("\n".join(lines) + "\n")
    rec = open_recording(path)
    s = rec.scan()
    assert s.ranges.shape == (5, 181) and s.range_max == 30.0
    np.testing.assert_allclose(s.ranges[3], 1.0 + np.degrees(s.angles) / 100, atol=1e-5)
    warning = [w for w in rec.warnings if "ROBOTLASER1" in w]
    assert len(warning) == 1 and "coincide" in warning[0] and "360 beams of 2 lines" in warning[0]
