"""Bad input: every failure is a RecordingError naming the file and the problem, never a rosbags traceback."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from lego_slam.core.errors import RecordingError
from lego_slam.io import open_recording
from lego_slam.io.writer import BagWriter


def _scan_bag(path, storage="mcap", n=50, ranges=None):
    with BagWriter(path, storage=storage) as w:
        for i in range(n):
            r = np.linspace(0.5, 3.0, 30) if ranges is None else ranges
            w.scan(
                "/scan",
                100.0 + 0.1 * i,
                r,
                angle_min=-1.0,
                angle_increment=0.07,
                range_min=0.02,
                range_max=5.6,
            )
            w.odometry("/odom", 100.0 + 0.1 * i, [0.1 * i, 0, 0], [1, 0, 0])
    return path


def test_missing_path(tmp_path):
    with pytest.raises(RecordingError, match=r"nothere\.bag: no such file or folder"):
        open_recording(tmp_path / "nothere.bag")


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("picture.png", b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, "unknown recording format"),
        ("empty.mcap", b"", "the file is empty"),
        ("fake.mcap", b"not an mcap at all", "not a valid mcap file"),
        ("fake.db3", b"not sqlite", "not a valid db3 file"),
        ("data.bin", bytes(range(256)), "unknown recording format"),
    ],
)
def test_unknown_or_fake_format(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(RecordingError, match=re.escape(name) + ": .*" + message):
        open_recording(p)


def test_folder_that_is_not_a_bag(tmp_path):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("x")
    with pytest.raises(RecordingError, match="notes: folder is not a ROS 2 bag"):
        open_recording(tmp_path / "notes")


@pytest.mark.parametrize("fraction", [0.3, 0.97])
def test_truncated_sqlite3_bag_copy(tmp_path, fraction):
    bag = _scan_bag(tmp_path / "good", "sqlite3")
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    (f,) = cut.glob("*.db3")
    f.write_bytes(f.read_bytes()[: int(f.stat().st_size * fraction)])
    with pytest.raises(RecordingError, match=r"^cut: cannot (open|read) the bag; it is truncated") as info:
        open_recording(cut)
    assert "Traceback" not in str(info.value) and "sqlite3" in str(info.value)
    # the original is untouched and still reads
    assert len(open_recording(bag).scan()) == 50


def test_truncated_mcap_reads_up_to_the_cut(tmp_path):
    """An interrupted recording: an MCAP file without its end is read record by record, with a note."""
    bag = tmp_path / "good"
    with BagWriter(bag) as w:
        for i in range(1500):
            w.scan(
                "/scan",
                100.0 + 0.1 * i,
                np.full(681, float(i)),
                angle_min=-2.0,
                angle_increment=0.006,
                range_min=0.0,
                range_max=1e4,
            )
    (f,) = bag.glob("*.mcap")
    size = f.stat().st_size
    for fraction, min_scans in ((0.5, 500), (0.999, 1400)):
        cut = tmp_path / f"cut{fraction}"
        shutil.copytree(bag, cut)
        (g,) = cut.glob("*.mcap")
        g.write_bytes(f.read_bytes()[: int(size * fraction)])
        rec = open_recording(cut)
        s = rec.scan()
        # every scan read is a complete, correct one: scan i holds the value i
        assert min_scans <= len(s) < 1500 or fraction > 0.99
        np.testing.assert_array_equal(s.ranges[:, 0], np.arange(len(s)))
        np.testing.assert_array_equal(s.ranges[:, -1], np.arange(len(s)))
        assert any("one by one" in w and "mcap recover" in w for w in rec.warnings)
        assert rec.metadata["index"].startswith("rebuilt")
    # garbage instead of a file: still an error naming it
    junk = tmp_path / "junk"
    shutil.copytree(bag, junk)
    (g,) = junk.glob("*.mcap")
    g.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 200)
    with pytest.raises(RecordingError, match=r"^junk: cannot open the bag"):
        open_recording(junk)


def test_bag_folder_without_metadata(tmp_path):
    bag = _scan_bag(tmp_path / "b")
    (bag / "metadata.yaml").unlink()
    rec = open_recording(bag)
    assert len(rec.scan()) == 50 and any("metadata.yaml is missing" in w for w in rec.warnings)


def test_corrupt_metadata_and_missing_storage_file(tmp_path):
    bag = _scan_bag(tmp_path / "b")
    broken = tmp_path / "broken_meta"
    shutil.copytree(bag, broken)
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    rec = open_recording(broken)  # the storage file alone is intact: read it, and say so
    assert len(rec.scan()) == 50
    assert any("metadata.yaml cannot be used" in w and "reindex" in w for w in rec.warnings)
    missing = tmp_path / "missing_file"
    shutil.copytree(bag, missing)
    for p in missing.glob("*.mcap"):
        p.unlink()
    with pytest.raises(RecordingError, match=r"missing_file: cannot open the bag.*missing"):
        open_recording(missing)


def test_bag_without_laser_topic(tmp_path):
    path = tmp_path / "odom_only"
    with BagWriter(path) as w:
        w.odometry("/odom", 1.0, [0, 0, 0], [0, 0, 0])
    rec = open_recording(path)
    assert len(rec.odom()) == 1
    with pytest.raises(
        RecordingError,
        match=r"odom_only: no laser scan topic in the recording; topics: /odom \[nav_msgs/msg/Odometry\]",
    ):
        rec.scan()
    with pytest.raises(RecordingError, match=r"no laser scan topic '/base_scan'"):
        rec.scan("/base_scan")
    for accessor in (rec.imu_stream, rec.joints, rec.image, rec.camera):
        with pytest.raises(RecordingError, match="odom_only: no .* topic"):
            accessor()


def test_unknown_message_type_is_listed_and_skipped(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.msg import get_types_from_msg

    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(get_types_from_msg("int32 level\nstring label", "lego_msgs/msg/Battery"))
    path = tmp_path / "custom"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/battery", "lego_msgs/msg/Battery", typestore=ts)
        s = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        T = ts.types
        for i in range(3):
            msg = T["lego_msgs/msg/Battery"](level=80 - i, label="ev3")
            w.write(c, 10**9 * (i + 1), ts.serialize_cdr(msg, "lego_msgs/msg/Battery"))
        hdr = T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="laser"
        )
        scan = T["sensor_msgs/msg/LaserScan"](
            header=hdr,
            angle_min=-1.0,
            angle_max=1.0,
            angle_increment=1.0,
            time_increment=0.0,
            scan_time=0.0,
            range_min=0.0,
            range_max=10.0,
            ranges=np.array([1.0, 2.0, 3.0], np.float32),
            intensities=np.zeros(0, np.float32),
        )
        w.write(s, 10**9, ts.serialize_cdr(scan, "sensor_msgs/msg/LaserScan"))
    rec = open_recording(path)
    info = rec.topic("/battery")
    assert (info.msgtype, info.count) == ("lego_msgs/msg/Battery", 3)
    assert any("/battery" in w and "not read" in w for w in rec.warnings)
    np.testing.assert_array_equal(rec.scan().ranges, [[1.0, 2.0, 3.0]])
    with pytest.raises(
        RecordingError,
        match=r"custom: topic '/battery' has type lego_msgs/msg/Battery, which is not a laser scan type",
    ):
        rec.scan("/battery")


def test_nan_inf_zero_ranges_kept_and_masked(tmp_path):
    r = np.array([np.nan, np.inf, 0.0, 0.01, 1.0, 6.0, 2.5], dtype=np.float32)
    rec = open_recording(_scan_bag(tmp_path / "odd", ranges=r, n=3))
    s = rec.scan()
    np.testing.assert_array_equal(s.ranges[0], r)
    assert s.valid()[0].tolist() == [False, False, False, False, True, False, True]


@pytest.mark.parametrize("bad", [np.nan, np.inf, 0.0])
def test_no_valid_beam_at_all(tmp_path, bad):
    rec = open_recording(_scan_bag(tmp_path / "dead", ranges=np.full(30, bad), n=4))
    assert rec.scans["/scan"].ranges.shape == (4, 30)  # the data is there as recorded
    with pytest.raises(RecordingError, match=r"dead: scan topic '/scan' has 4 scans but not one valid beam"):
        rec.scan()
