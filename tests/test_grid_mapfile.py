"""lego_slam.grid.mapfile: map_saver-compatible PGM + YAML, loading as Nav2 does, /map in a bag."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core.errors import MapError
from lego_slam.grid import GridSpec, load_map, read_pgm, save_map, write_map_bag

SMALL = np.array([[-1, 0, 100], [0, 0, 50]], dtype=np.int8)  # row 0 = origin (bottom)
SPEC = GridSpec(3, 2, 0.05, (-10.0, -10.0, 0.0))


def test_nav2_bytes(tmp_path):
    y, p = save_map(tmp_path / "m.yaml", SMALL, SPEC)
    assert p == tmp_path / "m.pgm"
    # flipped: the top row of the image is the last row of the grid; 50 is between the thresholds
    assert p.read_bytes() == b"P5\n3 2\n255\n" + bytes([254, 254, 205, 205, 254, 0])
    assert y.read_text() == (
        "image: m.pgm\nmode: trinary\nresolution: 0.05\norigin: [-10, -10, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196"
    )


def test_ros1_bytes(tmp_path):
    y, p = save_map(tmp_path / "m.yaml", SMALL, SPEC, flavor="ros1")
    assert p.read_bytes() == b"P5\n# CREATOR: map_saver.cpp 0.050 m/pix\n3 2\n255\n" + bytes(
        [254, 254, 205, 205, 254, 0]
    )
    assert y.read_text() == (
        "image: m.pgm\nresolution: 0.050000\norigin: [-10.000000, -10.000000, 0.000000]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n\n"
    )


def test_yaml_numbers_like_yaml_cpp(tmp_path):
    spec = GridSpec(3, 2, 0.025, (-6.68, -8.05, 0.0))
    y, _ = save_map(tmp_path / "a.yaml", SMALL, spec)
    assert "resolution: 0.025\norigin: [-6.68, -8.05, 0]\n" in y.read_text()
    # yaml-cpp's 3 digits would turn -12.345 into -12.3: the exact value is written instead
    spec = GridSpec(3, 2, 0.05, (-12.345, 1234.5, 0.0))
    y, _ = save_map(tmp_path / "b.yaml", SMALL, spec)
    assert "origin: [-12.345, 1234.5, 0]" in y.read_text()
    assert load_map(y)[1] == spec


@pytest.mark.parametrize("flavor", ["nav2", "ros1"])
def test_round_trip_is_identical(tmp_path, flavor):
    rng = np.random.default_rng(3)
    occ = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(37, 53))
    spec = GridSpec(53, 37, 0.05, (-1.25, 3.5, 0.0), "map")
    y, p = save_map(tmp_path / "sub" / "map.yaml", occ, spec, flavor=flavor)
    back, spec2, meta = load_map(y)
    np.testing.assert_array_equal(back, occ)
    assert back.dtype == np.int8 and spec2 == spec
    assert meta.image == p and meta.mode == "trinary" and meta.negate == 0
    # writing the loaded map again gives the same bytes
    y2, p2 = save_map(tmp_path / "again.yaml", back, spec2, flavor=flavor)
    assert p2.read_bytes() == p.read_bytes()
    assert y2.read_text() == y.read_text().replace("map.pgm", "again.pgm")
    # nothing but the two files is left behind (atomic writes clean up)
    assert sorted(f.name for f in (tmp_path / "sub").iterdir()) == ["map.pgm", "map.yaml"]


def test_loading_follows_nav2(tmp_path):
    # A map written by Nav2 with its default free_thresh 0.25: grey 205 loads as FREE there
    # (1 - 205/255 = 0.196 < 0.25) -- the reason save_map writes 0.196.
    (tmp_path / "n.pgm").write_bytes(b"P5\n# a comment\n3 1\n# another\n255\n" + bytes([0, 205, 254]))
    (tmp_path / "n.yaml").write_text(
        "image: n.pgm\nmode: trinary\nresolution: 0.1\norigin: [0.5, -1, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
    occ, spec, _ = load_map(tmp_path / "n.yaml")
    assert occ.tolist() == [[100, 0, 0]]
    assert spec == GridSpec(3, 1, 0.1, (0.5, -1.0, 0.0))
    # negate swaps black and white; scale mode keeps intermediate values
    (tmp_path / "n.yaml").write_text(
        "image: n.pgm\nresolution: 0.1\norigin: [0.5, -1, 0]\nnegate: 1\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    assert load_map(tmp_path / "n.yaml")[0].tolist() == [[0, 100, 100]]  # occ = grey / 255
    (tmp_path / "g.pgm").write_bytes(b"P5\n2 1\n255\n" + bytes([128, 180]))
    (tmp_path / "g.yaml").write_text(
        "image: g.pgm\nmode: scale\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
    occ, _, _ = load_map(tmp_path / "g.yaml")
    expected = [round((1 - g / 255 - 0.25) / 0.4 * 100) for g in (128, 180)]
    assert occ.tolist() == [expected]


def test_plain_pgm_and_maxval(tmp_path):
    (tmp_path / "a.pgm").write_text("P2\n2 2\n15\n0 15\n15 0\n")
    np.testing.assert_array_equal(read_pgm(tmp_path / "a.pgm"), [[0, 255], [255, 0]])


@pytest.mark.parametrize(
    "pgm, yaml_text, match",
    [
        (b"P6\n1 1\n255\n\x00\x00\x00", None, "not a greyscale PGM"),
        (b"P5\n4 4\n255\n\x00\x00", None, "2 pixel bytes"),
        (b"P5\n1 1\n", None, "truncated"),
        (b"P5\n1 1\n255\n\x00", "image: m.pgm\nresolution: 0.1\n", "missing key 'origin'"),
        (
            b"P5\n1 1\n255\n\x00",
            "image: m.pgm\nresolution: 0.1\norigin: [0, 0]\noccupied_thresh: 0.6\nfree_thresh: 0.2\n",
            "3 numbers",
        ),
        (
            None,
            "image: nothere.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.2\noccupied_thresh: 0.6\n",
            "does not exist",
        ),
    ],
)
def test_bad_files_raise_map_error(tmp_path, pgm, yaml_text, match):
    if pgm is not None:
        (tmp_path / "m.pgm").write_bytes(pgm)
    if yaml_text is None:
        yaml_text = "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    (tmp_path / "m.yaml").write_text(yaml_text)
    with pytest.raises(MapError, match=match):
        load_map(tmp_path / "m.yaml")


def test_save_rejects_bad_input(tmp_path):
    with pytest.raises(MapError, match="does not match"):
        save_map(tmp_path / "m.yaml", SMALL.T, SPEC)
    with pytest.raises(MapError, match="free_thresh < occupied_thresh"):
        save_map(tmp_path / "m.yaml", SMALL, SPEC, free_thresh=0.7)
    with pytest.raises(MapError, match="flavor"):
        save_map(tmp_path / "m.yaml", SMALL, SPEC, flavor="ros3")
    assert not any(tmp_path.iterdir())


def test_map_in_a_bag(tmp_path):
    pytest.importorskip("lego_slam.io.writer", reason="the bag writer (io helper) has not landed yet")
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability

    rng = np.random.default_rng(0)
    occ = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(6, 9))
    spec = GridSpec(9, 6, 0.05, (-0.2, 0.3, 0.0))
    bag = write_map_bag(tmp_path / "mapbag", occ, spec, stamp=12.5)
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/map"]
        assert conns and conns[0].msgtype == "nav_msgs/msg/OccupancyGrid"
        # latched, like map_server's /map: a late viewer still gets the one message
        assert [q.durability for q in conns[0].ext.offered_qos_profiles] == [QosDurability.TRANSIENT_LOCAL]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(msgs) == 1
    m = msgs[0]
    assert (m.info.width, m.info.height) == (9, 6) and m.info.resolution == pytest.approx(0.05)
    assert (m.info.origin.position.x, m.info.origin.position.y) == pytest.approx((-0.2, 0.3))
    assert m.header.frame_id == "map"
    assert m.header.stamp.sec == 12 and m.header.stamp.nanosec == 500_000_000
    np.testing.assert_array_equal(np.asarray(m.data, dtype=np.int8).reshape(6, 9), occ)
