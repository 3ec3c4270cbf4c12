"""decode_image: every raw encoding the kit reads, row padding, byte order, and the errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lego_slam.io.decode import decode_image


def _raw(img, encoding, *, pad=0, big=False):
    img = np.ascontiguousarray(img)
    h, w = img.shape[:2]
    if big:
        img = img.astype(img.dtype.newbyteorder(">"))
    rows = img.reshape(h, -1).view(np.uint8)
    rows = np.hstack([rows, np.zeros((h, pad), np.uint8)])
    return SimpleNamespace(
        height=h, width=w, encoding=encoding, is_bigendian=int(big), step=rows.shape[1], data=rows.ravel()
    )


def test_colour_encodings_become_bgr():
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 255, (5, 7, 3), dtype=np.uint8)
    np.testing.assert_array_equal(decode_image(_raw(bgr, "bgr8")), bgr)
    np.testing.assert_array_equal(decode_image(_raw(bgr[:, :, ::-1], "rgb8")), bgr)
    bgra = np.dstack([bgr, np.full((5, 7), 9, np.uint8)])
    np.testing.assert_array_equal(decode_image(_raw(bgra, "bgra8")), bgr)
    rgba = np.dstack([bgr[:, :, ::-1], np.full((5, 7), 9, np.uint8)])
    np.testing.assert_array_equal(decode_image(_raw(rgba, "rgba8")), bgr)
    # rows padded to a larger step (some drivers align rows)
    np.testing.assert_array_equal(decode_image(_raw(bgr, "bgr8", pad=3)), bgr)


def test_mono_and_depth_encodings():
    mono = np.arange(35, dtype=np.uint8).reshape(5, 7)
    np.testing.assert_array_equal(decode_image(_raw(mono, "mono8", pad=1)), mono)
    depth = (np.arange(35, dtype=np.uint16) * 1500).reshape(5, 7)
    out = decode_image(_raw(depth, "16UC1"))
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, depth)
    np.testing.assert_array_equal(decode_image(_raw(depth, "mono16", big=True)), depth)
    f = np.linspace(0.1, 3.0, 35, dtype=np.float32).reshape(5, 7)
    np.testing.assert_array_equal(decode_image(_raw(f, "32FC1")), f)


def test_compressed_and_errors():
    import cv2

    img = np.random.default_rng(1).integers(0, 255, (8, 8, 3), dtype=np.uint8)
    ok, png = cv2.imencode(".png", img)
    np.testing.assert_array_equal(decode_image(SimpleNamespace(format="png", data=png.ravel())), img)
    with pytest.raises(ValueError, match="cannot decode a 'jpeg' compressed image of 3 bytes"):
        decode_image(SimpleNamespace(format="jpeg", data=np.array([1, 2, 3], np.uint8)))
    with pytest.raises(ValueError, match="encoding 'bayer_rggb8' is not supported"):
        decode_image(_raw(np.zeros((2, 2), np.uint8), "bayer_rggb8"))


@pytest.mark.parametrize(
    ("store", "little"), [("ROS2_JAZZY", True), ("ROS2_JAZZY", False), ("ROS1_NOETIC", True)]
)
@pytest.mark.parametrize("frame", ["laser", "l", "base_laser_link", ""])
def test_fast_laserscan_matches_rosbags(store, little, frame):
    """The byte-level LaserScan parser agrees with rosbags' deserialiser (CDR LE/BE, ROS 1, any padding)."""
    from rosbags.typesys import Stores, get_typestore

    from lego_slam.io.decode import fast_laserscan

    ts = get_typestore(getattr(Stores, store))
    T = ts.types
    rng = np.random.default_rng(len(frame))
    hdr_kw = {"seq": 7} if store.startswith("ROS1") else {}
    hdr = T["std_msgs/msg/Header"](
        **hdr_kw, stamp=T["builtin_interfaces/msg/Time"](sec=1234, nanosec=5678), frame_id=frame
    )
    ranges = rng.uniform(0, 5, 37).astype(np.float32)
    ranges[3] = np.nan
    msg = T["sensor_msgs/msg/LaserScan"](
        header=hdr, angle_min=-1.25, angle_max=1.25, angle_increment=2.5 / 36, time_increment=1e-4,
        scan_time=0.1, range_min=0.02, range_max=5.6, ranges=ranges, intensities=rng.uniform(0, 1, 5).astype(np.float32),
    )  # fmt: skip
    if store.startswith("ROS1"):
        raw = bytes(ts.serialize_ros1(msg, "sensor_msgs/msg/LaserScan"))
        back = ts.deserialize_ros1(raw, "sensor_msgs/msg/LaserScan")
    else:
        raw = bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan", little_endian=little))
        back = ts.deserialize_cdr(raw, "sensor_msgs/msg/LaserScan")
    sec, nsec, fr, fields, r, inten = fast_laserscan(raw, cdr=not store.startswith("ROS1"))
    assert (sec, nsec, fr) == (back.header.stamp.sec, back.header.stamp.nanosec, back.header.frame_id)
    expect = [back.angle_min, back.angle_max, back.angle_increment, back.time_increment, back.scan_time,
              back.range_min, back.range_max]  # fmt: skip
    np.testing.assert_array_equal(fields, np.asarray(expect, np.float32))
    np.testing.assert_array_equal(r, back.ranges)
    np.testing.assert_array_equal(inten, back.intensities)
    # anything else (a cut message, another type) is refused rather than misread
    assert fast_laserscan(raw[:-6], cdr=not store.startswith("ROS1")) is None
