"""Benchmarks of lego_slam.io (run with ``./kit bench`` or ``pytest -s tests/benchmarks/bench_io.py``).

1. The Intel CARMEN log (13,631 scans): the kit's vectorised parser against
   a plain Python line-by-line parser of the same (already decompressed)
   text, and the total time to open the log.
2. A ROS 2 bag of 3,000 scans of 681 beams written in tmp: the kit's
   reader (``open_recording(...).scan()``) against a plain rosbags
   ``AnyReader`` loop that deserialises the same scans into a numpy array.
"""

from __future__ import annotations

import numpy as np
from timing import best_of

from lego_slam.io import open_recording
from lego_slam.io.writer import BagWriter


def _naive_carmen(text):
    stamps, ranges = [], []
    for line in text.splitlines():
        tok = line.split()
        if tok and tok[0] == "FLASER":
            n = int(tok[1])
            ranges.append([float(x) for x in tok[2 : 2 + n]])
            stamps.append(float(tok[2 + n + 6]))
    return np.asarray(stamps), np.asarray(ranges, dtype=np.float32)


def test_bench_intel_parse(shared_data):
    from lego_slam.io.carmen import parse_carmen, read_text

    path = shared_data("carmen/intel.clf.bz2")
    t_read, text = best_of(lambda: read_text(path))
    t_kit, rec = best_of(lambda: parse_carmen(text, path))
    t_naive, (stamps, ranges) = best_of(lambda: _naive_carmen(text))
    t_open, _ = best_of(lambda: open_recording(path))
    s = rec.scan()
    np.testing.assert_array_equal(s.ranges, ranges)
    np.testing.assert_array_equal(s.stamps, stamps)
    n = len(s)
    print(
        f"\nIntel CARMEN log, {n} scans + {len(rec.odom())} odometry lines ({len(text) / 1e6:.1f} MB of text):"
        f"\n  bzip2 decompression + decode    {t_read:.3f} s"
        f"\n  kit parse (FLASER, ODOM, PARAM) {t_kit:.3f} s  ({n / t_kit:,.0f} scans/s)"
        f"\n  plain Python parse (FLASER)     {t_naive:.3f} s  ({n / t_naive:,.0f} scans/s)"
        f"\n  kit open_recording, total       {t_open:.3f} s  ({n / t_open:,.0f} scans/s)"
        f"\n  kit parse speed-up vs plain: {t_naive / t_kit:.2f}x"
    )
    assert n == 13631
    assert t_kit < 0.8 * t_naive, "the vectorised parser must beat a plain Python loop that reads less"
    assert t_open < 5.0, "the Intel log must open in a few seconds"


def _write_bag(path, n=3000, beams=681):
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.02, 5.6, (n, beams)).astype(np.float32)
    with BagWriter(path) as w:
        for i in range(n):
            w.scan(
                "/scan",
                1000.0 + 0.1 * i,
                ranges[i],
                angle_min=-2.0862,
                angle_increment=0.0061359,
                range_min=0.02,
                range_max=5.6,
            )
    return ranges


def _plain_anyreader(path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    stamps, rows = [], []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/scan"]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            rows.append(msg.ranges)
    return np.asarray(stamps), np.vstack(rows)


def test_bench_bag_reader_vs_anyreader(tmp_path):
    path = tmp_path / "scans"
    ranges = _write_bag(path)
    t_kit, scans = best_of(lambda: open_recording(path).scan())
    t_plain, (stamps, plain) = best_of(lambda: _plain_anyreader(path))
    np.testing.assert_array_equal(scans.ranges, ranges)
    np.testing.assert_array_equal(plain, ranges)
    n = len(scans)
    print(
        f"\nROS 2 mcap bag, {n} scans x {scans.n_beams} beams:"
        f"\n  kit open_recording().scan()   {t_kit:.3f} s  ({n / t_kit:,.0f} scans/s)"
        f"\n  plain rosbags AnyReader loop  {t_plain:.3f} s  ({n / t_plain:,.0f} scans/s)"
        f"\n  kit / plain time ratio: {t_kit / t_plain:.2f}"
    )
    assert t_kit < 1.5 * t_plain, "the kit's reader must not cost much more than a bare rosbags loop"


def _camera_bag(path, n=300):
    import cv2

    rng = np.random.default_rng(1)
    base = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    with BagWriter(path) as w:
        for i in range(n):
            ok, jpg = cv2.imencode(".jpg", np.roll(base, 3 * i, axis=1))
            w.compressed_image("/camera/camera/color/image_raw/compressed", 10.0 + i / 30, jpg.tobytes())
            w.scan(
                "/scan",
                10.0 + i / 30,
                np.ones(681),
                angle_min=-2.0862,
                angle_increment=0.0061359,
                range_min=0.02,
                range_max=5.6,
            )


def _plain_images(path):
    import cv2
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    n = 0
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/CompressedImage"]
        for conn, _, raw in reader.messages(connections=conns):
            img = cv2.imdecode(reader.deserialize(raw, conn.msgtype).data, cv2.IMREAD_COLOR)
            n += img.shape[0] > 0
    return n


def test_bench_lazy_images(tmp_path):
    path = tmp_path / "camera"
    _camera_bag(path)
    t_open, rec = best_of(lambda: open_recording(path))
    stream = rec.image()
    t_iter, n = best_of(lambda: sum(1 for _ in stream))
    t_plain, n_plain = best_of(lambda: _plain_images(path))
    picks = np.random.default_rng(2).integers(0, len(stream), 20)
    t_random, _ = best_of(lambda: [stream.frame(int(i)) for i in picks])
    print(
        f"\nROS 2 mcap camera bag, {len(stream)} JPEG frames 640x480 (+ scans):"
        f"\n  kit open_recording (indexes images)  {t_open:.3f} s"
        f"\n  kit iterate + decode every frame     {t_iter:.3f} s  ({n / t_iter:.0f} frames/s)"
        f"\n  plain AnyReader loop + cv2.imdecode  {t_plain:.3f} s  ({n_plain / t_plain:.0f} frames/s)"
        f"\n  kit random frame access              {1000 * t_random / len(picks):.1f} ms/frame"
        f"\n  kit / plain iteration time ratio: {t_iter / t_plain:.2f}"
    )
    assert n == n_plain == 300
    assert t_iter < 1.5 * t_plain, "streaming frames through the kit must cost about what a plain loop costs"
    assert t_random / len(picks) < 5 * t_iter / n + 0.05, (
        "random access must not read the whole bag per frame"
    )
