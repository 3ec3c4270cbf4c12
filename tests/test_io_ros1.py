"""ROS 1 bags: the real bag with the broken index, and bags written with rosbags (all chunk compressions)."""

from __future__ import annotations

import hashlib
import shutil

import numpy as np
import pytest
from helpers import laser_scan

from lego_slam.core import geometry as geo
from lego_slam.core.errors import RecordingError
from lego_slam.io import open_recording
from lego_slam.io.recording import Recording
from lego_slam.io.ros1 import Ros1ScanSource
from lego_slam.io.rosbag import read_bag

DEMO = "rosbag1/laser_scan_matcher_demo.bag"


def test_demo_bag_with_broken_index(shared_data):
    path = shared_data(DEMO)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    rec = open_recording(path)
    assert rec.format == "ros1" and rec.storage is None
    s = rec.scan()
    assert s.ranges.shape == (360, 681)
    assert s.frame_id == "laser"  # ROS 1 '/laser' without the leading slash
    assert s.angle_min == pytest.approx(-2.0862, abs=1e-4) and s.angle_max == pytest.approx(2.0862, abs=1e-4)
    assert s.angle_increment == pytest.approx(0.00614, abs=1e-5)
    assert (s.range_min, s.range_max) == (pytest.approx(0.02), pytest.approx(5.6))
    assert rec.duration == pytest.approx(35.8, abs=0.05)
    assert np.all(np.diff(s.stamps) > 0)
    assert [(t.name, t.msgtype, t.count) for t in rec.topics] == [("/scan", "sensor_msgs/msg/LaserScan", 360)]
    assert any("read_index_data" in w and "reindex" in w for w in rec.warnings)
    assert rec.metadata["index"].startswith("rebuilt")
    assert not rec.odometry and not rec.tf.frames()
    # the file is only read
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest


def test_demo_bag_rosbags_still_fails(shared_data):
    """Guards the reason for the fallback: if rosbags learns to read this bag, revisit ros1.py."""
    from rosbags.highlevel import AnyReader

    with pytest.raises(AssertionError), AnyReader([shared_data(DEMO)]):
        pass


def _write_ros1(path, compression=None, n=12):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.msg import get_types_from_msg

    ts = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in ts.types:  # not in rosbags' Noetic store
        ts.register(
            get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
        )
    T = ts.types
    rng = np.random.default_rng(5)
    ranges = rng.uniform(0.1, 4.0, (n, 90)).astype(np.float32)
    t0 = 1_282_836_370.5
    w = Writer(path)
    if compression:
        w.set_compression(getattr(Writer.CompressionFormat, compression))
    with w:
        c_scan = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        for i in range(n):
            t = t0 + 0.1 * i
            sec, nsec = int(t), int(round((t - int(t)) * 1e9))
            stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
            hdr = T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="/laser")
            scan = laser_scan(T, hdr, ranges[i], angle_min=-1.5, angle_max=1.5, range_max=4.5)
            ns = sec * 1_000_000_000 + nsec
            w.write(c_scan, ns, ts.serialize_ros1(scan, "sensor_msgs/msg/LaserScan"))
            q = geo.quat_from_yaw(0.1 * i)
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=0.1 * i, y=0.0, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            )
            odom = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="/odom"),
                child_frame_id="/base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=1.0),
                    ),
                    covariance=np.zeros(36),
                ),
            )
            w.write(c_odom, ns, ts.serialize_ros1(odom, "nav_msgs/msg/Odometry"))
            tr = T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="/odom"),
                child_frame_id="/base_link",
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=0.1 * i, y=0.0, z=0.0),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
            )
            w.write(
                c_tf,
                ns,
                ts.serialize_ros1(T["tf2_msgs/msg/TFMessage"](transforms=[tr]), "tf2_msgs/msg/TFMessage"),
            )
    return t0 + 0.1 * np.arange(n), ranges


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_written_ros1_bag_both_ways(tmp_path, compression):
    path = tmp_path / "w.bag"
    stamps, ranges = _write_ros1(path, compression)
    rec = open_recording(path)  # rosbags path: the index is intact
    assert not any("index" in w for w in rec.warnings)
    # the same bag through the kit's record scanner gives the same streams
    scanned = read_bag(path, "ros1", lambda: Ros1ScanSource(path))
    for r in (rec, scanned):
        assert isinstance(r, Recording)
        s = r.scan()
        np.testing.assert_array_equal(s.ranges, ranges)
        np.testing.assert_allclose(s.stamps, stamps, atol=2e-9, rtol=0)
        assert s.frame_id == "laser" and s.range_max == pytest.approx(4.5)
        o = r.odom()
        np.testing.assert_allclose(o.poses[:, 2], 0.1 * np.arange(len(stamps)), atol=1e-12)
        assert (o.frame_id, o.child_frame_id) == ("odom", "base_link")
        T = r.tf.lookup("odom", "base_link", stamps[3] + 0.05)
        # float64 epoch seconds resolve 0.24 us, hence 1e-6 rather than 1e-9
        np.testing.assert_allclose(geo.se2_from_transform(T), [0.35, 0.0, 0.35], atol=1e-6)


def test_ros1_bag_with_index_cut_off(tmp_path):
    """A recording stopped before the index was written: the fallback reads every message."""
    path = tmp_path / "w.bag"
    stamps, ranges = _write_ros1(path, "BZ2", n=30)
    data = path.read_bytes()
    # drop the trailing connection / chunk-info records (the index) by cutting after the last chunk
    src = Ros1ScanSource(path)
    data_pos, dl, *_ = src._chunks[-1]
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: data_pos + dl])
    rec = open_recording(cut)
    np.testing.assert_array_equal(rec.scan().ranges, ranges)
    assert any("one by one" in w for w in rec.warnings)


def test_truncated_ros1_bag_mid_chunk(tmp_path):
    path = tmp_path / "w.bag"
    _write_ros1(path, None, n=30)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    rec = open_recording(cut)
    # uncompressed chunk cut in the middle: the messages before the cut are read, and it says so
    assert 0 < len(rec.scan()) < 30
    assert any("cut short" in w for w in rec.warnings)


def test_not_a_ros1_bag(tmp_path):
    bad = tmp_path / "junk.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\xff" * 64)
    with pytest.raises(RecordingError, match=r"junk\.bag"):
        open_recording(bad)
    other = tmp_path / "text.bag"
    other.write_text("hello")
    with pytest.raises(RecordingError, match=r"text\.bag: not a valid bag file"):
        open_recording(other)


def test_copy_of_demo_bag_truncated(shared_data, tmp_path):
    cut = tmp_path / "demo_cut.bag"
    shutil.copyfile(shared_data(DEMO), cut)
    with open(cut, "r+b") as f:
        f.truncate(500_000)
    rec = open_recording(cut)
    assert 100 < len(rec.scan()) < 360
    assert any("cut short" in w for w in rec.warnings)


def test_ros1_camera_topics(tmp_path):
    """ROS 1 field names (CameraInfo K/D/R/P) and ROS 1 headers (seq first) of raw and compressed images."""
    import cv2
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    rng = np.random.default_rng(8)
    frames = [rng.integers(0, 255, (4, 6, 3), dtype=np.uint8) for _ in range(4)]
    K = np.array([[300.0, 0, 3], [0, 301.0, 2], [0, 0, 1]])
    path = tmp_path / "cam.bag"
    with Writer(path) as w:
        c_info = w.add_connection("/cam/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts)
        c_raw = w.add_connection("/cam/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        c_jpg = w.add_connection("/cam/image_raw/compressed", "sensor_msgs/msg/CompressedImage", typestore=ts)
        for i, img in enumerate(frames):
            stamp = T["builtin_interfaces/msg/Time"](sec=1000 + i, nanosec=250_000_000)
            hdr = T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="/camera_optical")
            ns = (1000 + i) * 10**9 + 250_000_000 + 1000  # log time slightly after the header stamp
            info = T["sensor_msgs/msg/CameraInfo"](
                header=hdr,
                height=4,
                width=6,
                distortion_model="plumb_bob",
                D=np.array([0.1, 0, 0, 0, 0.0]),
                K=K.ravel(),
                R=np.eye(3).ravel(),
                P=np.hstack([K, np.zeros((3, 1))]).ravel(),
                binning_x=0,
                binning_y=0,
                roi=T["sensor_msgs/msg/RegionOfInterest"](
                    x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
                ),
            )
            w.write(c_info, ns, ts.serialize_ros1(info, "sensor_msgs/msg/CameraInfo"))
            raw = T["sensor_msgs/msg/Image"](
                header=hdr,
                height=4,
                width=6,
                encoding="rgb8",
                is_bigendian=0,
                step=18,
                data=img[:, :, ::-1].ravel().copy(),
            )
            w.write(c_raw, ns, ts.serialize_ros1(raw, "sensor_msgs/msg/Image"))
            ok, png = cv2.imencode(".png", img)
            comp = T["sensor_msgs/msg/CompressedImage"](header=hdr, format="png", data=png.ravel())
            w.write(c_jpg, ns, ts.serialize_ros1(comp, "sensor_msgs/msg/CompressedImage"))
    for rec in (open_recording(path), read_bag(path, "ros1", lambda: Ros1ScanSource(path))):
        cam = rec.camera()
        np.testing.assert_array_equal(cam.K, K)
        assert (
            cam.D[0] == pytest.approx(0.1)
            and cam.frame_id == "camera_optical"
            and (cam.width, cam.height) == (6, 4)
        )
        for topic in ("/cam/image_raw", "/cam/image_raw/compressed"):
            im = rec.image(topic)
            # header stamps (not log times), read from the raw ROS 1 header whose seq comes first
            np.testing.assert_allclose(im.stamps, 1000.25 + np.arange(4), atol=1e-6)
            for k, (_, img) in enumerate(im):
                np.testing.assert_array_equal(img, frames[k])


@pytest.mark.slow
def test_ros1_bag_with_a_damaged_chunk(tmp_path):
    """Index intact, one compressed chunk overwritten: the other chunks are still read, with a note."""
    path = tmp_path / "w.bag"
    stamps, ranges = _write_ros1(path, "BZ2", n=2500)
    chunks = Ros1ScanSource(path)._chunks
    assert len(chunks) >= 2
    data = bytearray(path.read_bytes())
    data_pos, dl, *_ = chunks[0]
    data[data_pos + dl // 2 : data_pos + dl // 2 + 64] = b"\x00" * 64
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    rec = open_recording(bad)
    s = rec.scan()
    assert 0 < len(s) < 2500
    # the scans read are the right ones, at their own stamps
    idx = np.searchsorted(stamps, s.stamps - 1e-6)
    np.testing.assert_array_equal(s.ranges, ranges[idx])
    assert any("cannot be decompressed" in w and "skipped" in w for w in rec.warnings)
    assert any("one by one" in w for w in rec.warnings)
