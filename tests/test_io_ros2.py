"""ROS 2 bags: write every message type with BagWriter, read it back (mcap and sqlite3)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from helpers import laser_scan

from lego_slam.core import geometry as geo
from lego_slam.core.errors import RecordingError
from lego_slam.core.trajectory import Trajectory
from lego_slam.io import CameraInfo, open_recording
from lego_slam.io.writer import BagWriter

N_SCANS, N_BEAMS = 20, 181
ANGLE_MIN, ANGLE_INC = -2.0, 4.0 / 180


def _scene(rng):
    t = 1_700_000_000.0 + np.arange(N_SCANS) * 0.1
    ranges = rng.uniform(0.1, 5.0, (N_SCANS, N_BEAMS)).astype(np.float32)
    ranges[3, 5] = np.nan
    ranges[4, 6] = np.inf
    ranges[5, 7] = 0.0
    poses = np.column_stack([0.05 * np.arange(N_SCANS), 0.01 * np.arange(N_SCANS), 0.02 * np.arange(N_SCANS)])
    return t, ranges, poses


def _write_all(path, storage, rng):
    t, ranges, poses = _scene(rng)
    bgr = rng.integers(0, 255, (6, 8, 3), dtype=np.uint8)
    import cv2

    ok, png = cv2.imencode(".png", bgr)
    assert ok
    info = CameraInfo(
        width=8,
        height=6,
        K=np.array([[500.0, 0, 4.0], [0, 501.0, 3.0], [0, 0, 1]]),
        D=np.array([0.1, -0.05, 0.001, 0.002, 0.01]),
        frame_id="camera_color_optical_frame",
    )
    T_base_laser = geo.transform_from_se2([0.08, 0.0, 0.0], z=0.12)
    with BagWriter(path, storage=storage) as w:
        w.tf(t[0], [("base_link", "laser", T_base_laser)], static=True)
        for i in range(N_SCANS):
            w.scan(
                "/scan",
                t[i],
                ranges[i],
                angle_min=ANGLE_MIN,
                angle_increment=ANGLE_INC,
                range_min=0.02,
                range_max=5.6,
                scan_time=0.1,
                intensities=np.full(N_BEAMS, float(i)),
            )
            w.odometry("/odom", t[i], poses[i], [0.5, 0.0, 0.2])
            w.joint_states(
                "/joint_states",
                t[i],
                ["left_wheel_joint", "right_wheel_joint"],
                [0.1 * i, 0.2 * i],
                [1.0, 2.0],
            )
            w.imu("/imu", t[i], angular_velocity=[0.0, 0.0, 0.2 + i], linear_acceleration=[0.0, 0.0, 9.81])
            w.tf(t[i], [("odom", "base_link", geo.transform_from_se2(poses[i]))])
            w.pose_stamped("/ground_truth", t[i], geo.transform_from_se2(poses[i] + 0.01))
        for i in range(3):
            w.compressed_image("/camera/camera/color/image_raw/compressed", t[i], png.tobytes(), format="png")
            w.image("/camera/raw", t[i], np.roll(bgr, i, axis=1), encoding="bgr8")
        w.image("/camera/rgb", t[0], bgr[:, :, ::-1], encoding="rgb8")
        w.image(
            "/camera/mono16", t[0], np.arange(48, dtype=np.uint16).reshape(6, 8) * 1000, encoding="mono16"
        )
        w.camera_info("/camera/camera/color/camera_info", t[0], info)
        w.occupancy_grid(
            "/map", t[-1], np.full((4, 5), -1, np.int8), resolution=0.05, origin_xyyaw=[-1, -1, 0]
        )
        w.path("/path", t[-1], Trajectory.from_se2(t, poses))
        w.marker_array(
            "/markers", t[-1], [{"type": "cube", "id": 7, "scale": (0.2, 0.2, 0.01), "text": "m7"}]
        )
        w.raw(
            "/battery",
            "std_msgs/msg/Float32",
            t[1],
            w.ts.types["std_msgs/msg/Float32"](data=7.5),
            log_time=t[2],
        )
    return t, ranges, poses, bgr, info, T_base_laser


@pytest.mark.slow
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_every_type(tmp_path, storage):
    rng = np.random.default_rng(1)
    path = tmp_path / f"bag_{storage}"
    t, ranges, poses, bgr, info, T_base_laser = _write_all(path, storage, rng)
    assert (path / "metadata.yaml").is_file()
    rec = open_recording(path)
    assert rec.format == "ros2" and rec.storage == storage

    s = rec.scan()
    np.testing.assert_array_equal(s.ranges, ranges)  # NaN, inf and 0 kept as recorded
    np.testing.assert_allclose(s.stamps, t, atol=2e-9, rtol=0)
    np.testing.assert_allclose(
        s.angles, ANGLE_MIN + np.arange(N_BEAMS) * ANGLE_INC, atol=1e-6
    )  # float32 fields
    assert (s.range_min, s.range_max, s.frame_id, s.scan_time) == (
        pytest.approx(0.02),
        pytest.approx(5.6),
        "laser",
        pytest.approx(0.1),
    )
    np.testing.assert_array_equal(s.intensities[:, 0], np.arange(N_SCANS, dtype=np.float32))
    v = s.valid()
    assert not v[3, 5] and not v[4, 6] and not v[5, 7] and v.sum() == ranges.size - 3

    o = rec.odom()
    np.testing.assert_allclose(o.poses, poses, atol=1e-12)
    np.testing.assert_allclose(o.velocities, [[0.5, 0.0, 0.2]] * N_SCANS)
    assert (o.frame_id, o.child_frame_id) == ("odom", "base_link")

    j = rec.joints()
    assert j.names == ["left_wheel_joint", "right_wheel_joint"] and j.units == "rad"
    np.testing.assert_allclose(j.positions[:, 1], 0.2 * np.arange(N_SCANS))
    np.testing.assert_allclose(j.velocities[0], [1.0, 2.0])

    imu = rec.imu_stream()
    assert np.isnan(imu.orientations).all()  # written without orientation
    np.testing.assert_allclose(imu.angular_velocity[:, 2], 0.2 + np.arange(N_SCANS))

    gt = rec.ground_truth
    assert gt is not None and gt.frame_id == "map"
    np.testing.assert_allclose(gt.se2, poses + 0.01, atol=1e-12)

    # TF: static mount and interpolated dynamic odom -> base_link
    np.testing.assert_allclose(rec.tf.lookup("base_link", "laser"), T_base_laser, atol=1e-12)
    tm = 0.5 * (t[2] + t[3])
    T = rec.tf.lookup("odom", "laser", tm)
    expect = geo.transform_from_se2(0.5 * (poses[2] + poses[3])) @ T_base_laser
    np.testing.assert_allclose(T, expect, atol=1e-9)
    assert set(rec.tf.frames()) == {"odom", "base_link", "laser"}

    # camera info and images (lazy)
    c = rec.camera()
    assert (c.width, c.height, c.distortion_model) == (8, 6, "plumb_bob")
    np.testing.assert_array_equal(c.K, info.K)
    np.testing.assert_array_equal(c.D, info.D)
    with pytest.raises(RecordingError, match="several camera image topics.*/camera/mono16.*--image-topic"):
        rec.image()  # four cameras: the user chooses
    comp = rec.image("/camera/camera/color/image_raw/compressed")
    assert comp.compressed and len(comp) == 3 and comp.encoding == "png"
    np.testing.assert_array_equal(comp.frame(2), bgr)
    raw = rec.image("/camera/raw")
    assert not raw.compressed and raw.encoding == "bgr8" and raw.frame_id == "camera_color_optical_frame"
    frames = list(raw)
    assert len(frames) == 3
    for i, (stamp, img) in enumerate(frames):
        assert stamp == pytest.approx(t[i], abs=2e-9)
        np.testing.assert_array_equal(img, np.roll(bgr, i, axis=1))
    np.testing.assert_array_equal(raw.frame(-1), np.roll(bgr, 2, axis=1))
    np.testing.assert_array_equal(rec.image("/camera/rgb").frame(0), bgr)
    rec.close()  # releases the bag kept open for images; a later read reopens it
    np.testing.assert_array_equal(rec.image("/camera/raw").frame(1), np.roll(bgr, 1, axis=1))
    np.testing.assert_array_equal(
        rec.image("/camera/mono16").frame(0), np.arange(48, dtype=np.uint16).reshape(6, 8) * 1000
    )

    counts = {ti.name: ti.count for ti in rec.topics}
    assert counts["/scan"] == N_SCANS and counts["/tf_static"] == 1 and counts["/map"] == 1
    types = {ti.name: ti.msgtype for ti in rec.topics}
    assert types["/markers"] == "visualization_msgs/msg/MarkerArray"
    assert types["/battery"] == "std_msgs/msg/Float32" and counts["/battery"] == 1
    assert rec.topic("/battery").first == pytest.approx(t[2])  # raw(): the log time given
    assert rec.start == pytest.approx(t[0]) and rec.end == pytest.approx(t[-1])
    assert any("/map" in w and "not read" in w for w in rec.warnings)


def test_anyreader_sees_topics_and_tf_static_qos(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    from rosbags.typesys import Stores, get_typestore

    path = tmp_path / "bag"
    t, ranges, poses, *_ = _write_all(path, "mcap", np.random.default_rng(2))
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/scan"] == "sensor_msgs/msg/LaserScan"
        assert types["/odom"] == "nav_msgs/msg/Odometry"
        assert types["/tf_static"] == "tf2_msgs/msg/TFMessage"
        assert types["/camera/camera/color/image_raw/compressed"] == "sensor_msgs/msg/CompressedImage"
        assert types["/ground_truth"] == "geometry_msgs/msg/PoseStamped"
        static = next(c for c in reader.connections if c.topic == "/tf_static")
        assert static.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
        conn = next(c for c in reader.connections if c.topic == "/scan")
        msgs = [reader.deserialize(raw, conn.msgtype) for _, _, raw in reader.messages([conn])]
    assert len(msgs) == N_SCANS
    np.testing.assert_array_equal(msgs[7].ranges, ranges[7])
    assert msgs[7].header.frame_id == "laser"


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_latched_topics_are_recorded_transient_local(tmp_path, storage):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    from rosbags.typesys import Stores, get_typestore

    path = tmp_path / "latched"
    with BagWriter(path, storage=storage, latched_topics=["/map"]) as w:
        assert w.latched == {"/map", "/tf_static"}
        w.occupancy_grid("/map", 1.0, np.zeros((2, 3), np.int8), resolution=0.05, origin_xyyaw=(0, 0, 0))
        w.occupancy_grid(
            "/map_updates", 1.0, np.zeros((2, 3), np.int8), resolution=0.05, origin_xyyaw=(0, 0, 0)
        )
        w.tf(1.0, [("base_link", "laser", np.eye(4))], static=True)
        w.tf(1.0, [("odom", "base_link", np.eye(4))])
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    transient = {t for t, q in qos.items() if [p.durability for p in q] == [QosDurability.TRANSIENT_LOCAL]}
    volatile = {t for t, q in qos.items() if [p.durability for p in q] == [QosDurability.VOLATILE]}
    assert transient == {"/map", "/tf_static"} and volatile == {"/map_updates", "/tf"}
    assert qos["/map"][0].depth == 1 and qos["/tf"][0].depth == 10
    # the QoS is in the bag's own metadata, where `ros2 bag play` reads it (version 9: named policies)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    durability = {
        m["topic_metadata"]["name"]: m["topic_metadata"]["offered_qos_profiles"][0]["durability"]
        for m in meta["topics_with_message_count"]
    }
    assert durability == {
        "/map": "transient_local",
        "/tf_static": "transient_local",
        "/map_updates": "volatile",
        "/tf": "volatile",
    }


def test_latched_topics_need_names(tmp_path):
    assert BagWriter(tmp_path / "one", latched_topics="/map").latched == {"/map", "/tf_static"}
    assert BagWriter(tmp_path / "none").latched == {"/tf_static"}
    with pytest.raises(RecordingError, match="latched_topics must be topic names"):
        BagWriter(tmp_path / "bad", latched_topics=["/map", None])


@pytest.mark.slow
def test_bare_mcap_and_db3_files(tmp_path):
    for storage, ext in (("mcap", ".mcap"), ("sqlite3", ".db3")):
        path = tmp_path / f"b_{storage}"
        _, ranges, *_ = _write_all(path, storage, np.random.default_rng(3))
        (bare,) = path.glob(f"*{ext}")
        rec = open_recording(bare)
        assert rec.storage == storage
        np.testing.assert_array_equal(rec.scan().ranges, ranges)


def test_writer_is_atomic(tmp_path):
    path = tmp_path / "bag"
    with BagWriter(path) as w:
        w.scan("/scan", 1.0, [1.0, 2.0], angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=5.0)
    before = sorted(p.name for p in path.iterdir())
    with pytest.raises(RuntimeError), BagWriter(path) as w:
        w.scan("/scan", 2.0, [3.0, 4.0], angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=5.0)
        raise RuntimeError("simulated crash half-way")
    assert sorted(p.name for p in path.iterdir()) == before
    np.testing.assert_array_equal(open_recording(path).scan().ranges, [[1.0, 2.0]])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    with pytest.raises(RecordingError, match="already has type"), BagWriter(tmp_path / "b2") as w:
        w.scan("/x", 1.0, [1.0], angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=5.0)
        w.pose_stamped("/x", 1.0, np.eye(4))
    assert not (tmp_path / "b2").exists()
    # a folder (or file) that is not a bag is never replaced
    precious = tmp_path / "homework"
    precious.mkdir()
    (precious / "notes.txt").write_text("keep me")
    with pytest.raises(RecordingError, match="refusing to replace a folder that is not a ROS 2 bag"):
        BagWriter(precious).open()
    assert (precious / "notes.txt").read_text() == "keep me"


def test_images_stream_instead_of_loading(tmp_path):
    """Opening a camera bag and decoding one frame touches a small fraction of the image bytes."""
    import tracemalloc

    path = tmp_path / "camera"
    n, shape = 150, (240, 320, 3)  # 35 MB of images; mcap chunks are 1 MB
    with BagWriter(path) as w:
        for i in range(n):
            w.image("/camera/raw", 10.0 + i / 30, np.full(shape, i, np.uint8), encoding="bgr8")
    total = n * int(np.prod(shape))
    open_recording(path).image().frame(0)  # warm up: imports are not what is measured
    tracemalloc.start()
    try:
        rec = open_recording(path)
        _, peak_open = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        img = rec.image().frame(41)
        _, peak_frame = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(rec.image()) == n
    with open_recording(path) as rec2:
        assert rec2.image().frame(3)[0, 0, 0] == 3
    np.testing.assert_allclose(rec.image().stamps, 10.0 + np.arange(n) / 30, atol=2e-9)
    assert img.shape == shape and (img == 41).all()
    assert peak_open < 0.2 * total, (peak_open, total)
    assert peak_frame < 0.2 * total, (peak_frame, total)
    # iteration yields every frame in order
    assert [int(im[0, 0, 0]) for _, im in rec.image().frames(range(0, n, 7))] == list(range(0, n, 7))


@pytest.mark.parametrize(("storage", "mode"), [("mcap", "STORAGE"), ("mcap", "FILE"), ("sqlite3", "MESSAGE")])
def test_zstd_compressed_bags(tmp_path, storage, mode):
    """Bags recorded with ros2 bag's --compression-mode file/message or mcap chunk compression."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    path = tmp_path / f"z_{storage}_{mode}"
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w = Writer(path, version=8, storage_plugin=plugin)
    w.set_compression(getattr(CompressionMode, mode), CompressionFormat.ZSTD)
    ranges = np.random.default_rng(4).uniform(0.1, 5, (10, 50)).astype(np.float32)
    with w:
        c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        for i in range(10):
            hdr = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=5, nanosec=i * 10**8), frame_id="laser"
            )
            msg = laser_scan(T, hdr, ranges[i], angle_min=-1.0, angle_max=1.0, range_max=6.0)
            w.write(c, 5 * 10**9 + i * 10**8, ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    s = open_recording(path).scan()
    np.testing.assert_array_equal(s.ranges, ranges)
    np.testing.assert_allclose(s.stamps, 5 + 0.1 * np.arange(10), atol=1e-9)


@pytest.mark.slow
def test_mcap_record_scan_reads_what_rosbags_reads(tmp_path):
    """With its footer damaged, a bag of every type read record by record equals the intact read."""
    import shutil

    path = tmp_path / "full"
    _write_all(path, "mcap", np.random.default_rng(6))
    good = open_recording(path)
    broken = tmp_path / "broken"
    shutil.copytree(path, broken)
    (f,) = broken.glob("*.mcap")
    f.write_bytes(f.read_bytes()[:-3])  # the footer's magic is gone: rosbags refuses the file
    rec = open_recording(broken)
    assert any("one by one" in w for w in rec.warnings)
    np.testing.assert_array_equal(rec.scan().ranges, good.scan().ranges)
    np.testing.assert_array_equal(rec.scan().stamps, good.scan().stamps)
    np.testing.assert_array_equal(rec.odom().poses, good.odom().poses)
    np.testing.assert_array_equal(rec.joints().positions, good.joints().positions)
    np.testing.assert_array_equal(rec.ground_truth.positions, good.ground_truth.positions)
    np.testing.assert_array_equal(
        rec.tf.lookup("odom", "laser", good.scan().stamps[4]),
        good.tf.lookup("odom", "laser", good.scan().stamps[4]),
    )
    for topic in good.images:
        assert len(rec.image(topic)) == len(good.image(topic))
        np.testing.assert_array_equal(rec.image(topic).frame(-1), good.image(topic).frame(-1))
    assert [(t.name, t.msgtype, t.count) for t in rec.topics] == [
        (t.name, t.msgtype, t.count) for t in good.topics
    ]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bags_are_written_in_jazzys_metadata_version_9(tmp_path, storage):
    """Version 9 metadata (named QoS policies in a YAML list, ros_distro, custom_data): the kit's reader and
    rosbags both read it back, latched QoS included."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    from rosbags.typesys import Stores, get_typestore

    from lego_slam import __version__

    path = tmp_path / "v9"
    with BagWriter(path, storage=storage) as w:
        w.scan("/scan", 1.5, np.ones(5), angle_min=-1.0, angle_increment=0.5, range_min=0.02, range_max=5.6)
        w.tf(1.5, [("base_link", "laser", np.eye(4))], static=True)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["ros_distro"]
    assert meta["custom_data"] == {"lego_slam.version": __version__}
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in meta["topics_with_message_count"]
    }
    assert (
        qos["/tf_static"][0]["durability"] == "transient_local"
        and qos["/scan"][0]["durability"] == "volatile"
    )
    rec = open_recording(path)
    assert rec.scan().ranges.tolist() == [[1.0] * 5] and rec.tf.frames() == ["base_link", "laser"]
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        static = next(c for c in reader.connections if c.topic == "/tf_static")
        assert static.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
        assert sum(1 for _ in reader.messages()) == 2
