"""World files: the default room, the marker frames, and clear errors for bad files."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.core.errors import WorldError
from lego_slam.sim.world import load_world

ROOM = data.path("worlds/room.yaml")


def test_room_layout():
    w = load_world(ROOM)
    assert w.bounds() == (0.0, 0.0, 5.0, 4.0)
    ids = [m.id for m in w.markers]
    assert len(ids) == len(set(ids)) == 60
    # every marker at one height, inside the room, 12 cm
    heights = np.array([m.position[2] for m in w.markers])
    assert np.allclose(heights, 0.25) and all(m.size == 0.12 for m in w.markers)
    # neighbours on the perimeter are 0.30 m apart
    bottom = sorted((m for m in w.markers if abs(m.position[1]) < 1e-9), key=lambda m: m.position[0])
    assert np.allclose(np.diff([m.position[0] for m in bottom]), 0.30)
    # edges: 4 outer + 1 partition + obstacles (cabinet 4, bin 8, legs 4x4, toolbox 4)
    assert w.segments().shape == (4 + 1 + 4 + 8 + 16 + 4, 4)
    # the toolbox (12 cm) is below the lidar plane
    assert len(w.segments(min_height=0.2)) == len(w.segments()) - 4


def test_marker_frames_face_into_the_room():
    w = load_world(ROOM)
    centre = np.array([2.5, 2.0])
    for m in w.markers:
        R = m.T_map_marker[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(R[:, 1], [0, 0, 1])  # y up
        if m.wall == "outer":  # z points towards the room's centre
            assert np.dot(R[:2, 2], centre - m.position[:2]) > 0
    # x to the right as seen from the room: for the wall y = 0 (seen looking -y) right is -x
    m0 = w.marker(0)
    assert np.allclose(m0.T_map_marker[:3, 0], [-1, 0, 0])
    c = m0.corners()  # TL, TR, BR, BL
    assert c[0, 0] > c[1, 0] and c[0, 2] > c[3, 2] and np.isclose(np.linalg.norm(c[0] - c[1]), 0.12)
    # the partition carries markers on both sides
    assert np.allclose(w.marker(56).T_map_marker[:3, 2], [1, 0, 0])
    assert np.allclose(w.marker(58).T_map_marker[:3, 2], [-1, 0, 0])


def test_robot_file_and_overrides(tmp_path):
    w = load_world(ROOM)
    assert w.robot.wheel_radius == 0.028 and w.robot.ticks_per_rev == 360
    assert w.lidar.n_beams == 681 and w.lidar.range_max == 5.6
    text = ROOM.read_text().replace(
        "robot_file: robots/ev3.yaml", f"robot_file: {ROOM.parent}/robots/ev3.yaml"
    )
    text += "\nrobot: {track_width: 0.14, gyro: {bias_deg_s: 0.5}}\n"
    p = tmp_path / "w.yaml"
    p.write_text(text)
    w2 = load_world(p)
    assert w2.robot.track_width == 0.14 and w2.robot.gyro.bias_deg_s == 0.5
    assert w2.robot.gyro.rate_hz == 50.0  # the rest of the gyro section kept


MINIMAL = """
walls:
  - {name: outer, closed: true, points: [[0, 0], [3, 0], [3, 2], [0, 2]]}
start: [1.0, 1.0, 0]
"""


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ("markers: {rows: [{wall: nowall, first_id: 0, spacing: 0.3}]}", "markers.rows[0]'.wall"),
        ("markers: {list: [{id: 3, wall: outer, along: 9.0}]}", "does not fit"),
        ("markers: {list: [{id: 3, wall: outer, along: 1}, {id: 3, wall: outer, along: 2}]}", "used twice"),
        (
            "markers: {dictionary: DICT_9X9_1, list: [{id: 3, wall: outer, along: 1}]}",
            "unknown ArUco dictionary",
        ),
        (
            "markers: {list: [{id: 77, wall: outer, along: 1, dictionary: DICT_4X4_50}]}",
            "outside DICT_4X4_50",
        ),
        ("obstacles: [{name: b, points: [[1, 1], [2, 2]]}]", "obstacles[0]'.points"),
        ("obstacles: [{name: b, box: {center: [0.4, 0.4], size: [-1, 1]}}]", "size must be positive"),
        ("robot: {wheel_radius: -0.01}", "robot.wheel_radius"),
        ("robot: {wheel_radius: fast}", "robot.wheel_radius' must be a number"),
        ("lidar: {beams: 10}", "unknown field(s) ['beams'] in 'lidar'"),
        ("colour: red", "unknown top-level field"),
        ("robot_file: missing.yaml", "cannot read"),
        ("routes: {loop: [[1, 1], [0.01, 1]]}", "routes.loop[1]"),
    ],
)
def test_bad_world_files_name_file_and_field(tmp_path, extra, needle):
    p = tmp_path / "bad.yaml"
    p.write_text(MINIMAL + extra + "\n")
    with pytest.raises(WorldError) as exc:
        load_world(p)
    assert str(p.name) in str(exc.value) and needle in str(exc.value)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("walls: [}", "not valid YAML"),
        ("- 1\n- 2\n", "mapping at the top level"),
        ("name: x\n", "'walls' must be a non-empty list"),
        ("walls: [{points: [[0, 0], [1, 0]]}]\nstart: [5, 5, 0]\n", "start"),
        ("walls: [{points: [[0, 0], [0, 0]]}]\n", "zero-length edge"),
    ],
)
def test_bad_yaml(tmp_path, text, needle):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(WorldError, match="bad.yaml") as exc:
        load_world(p)
    assert needle in str(exc.value)


def test_missing_file(tmp_path):
    with pytest.raises(WorldError, match="nothing.yaml"):
        load_world(tmp_path / "nothing.yaml")


@pytest.mark.slow
def test_a_second_world_without_code_changes():
    from lego_slam.sim.geometry2d import point_segment_distance
    from lego_slam.sim.record import simulate

    w = load_world(data.path("worlds/corridor.yaml"))
    assert {m.dictionary for m in w.markers} == {"DICT_6X6_250"} and len(w.markers) == 35
    assert w.robot.max_speed == 0.2 and w.robot.wheel_radius == 0.028  # override + robot file
    sim = simulate(w, "loop", 0, camera=False)
    assert np.linalg.norm(sim.drive.poses[-1, :2] - w.start[:2]) < 0.15
    assert point_segment_distance(sim.drive.poses[::20, :2], w.segments()).min() > 0.2
    # the 12 scans placed with the true pose lie on the corridor's walls
    seg = w.segments(min_height=0.2)
    k = len(sim.scan_stamps) // 2
    r = sim.scans[k].astype(float)
    ok = np.isfinite(r)
    pose = sim.drive.pose_at(sim.scan_stamps[k : k + 1] - sim.t0)[0]
    a = pose[2] + w.lidar.angles[ok]
    x = pose[0] + w.lidar.mount[0] * np.cos(pose[2]) + r[ok] * np.cos(a)
    y = pose[1] + w.lidar.mount[0] * np.sin(pose[2]) + r[ok] * np.sin(a)
    d = point_segment_distance(np.column_stack([x, y]), seg).min(axis=1)
    assert np.median(d) < 0.03


def test_robot_file_alone(tmp_path):
    from lego_slam.sim.params import load_robot_file

    robot, lidar, camera = load_robot_file(data.path("worlds/robots/ev3.yaml"))
    assert robot.true_track_width > robot.track_width and lidar.no_return == "inf"
    bad = tmp_path / "robot.yaml"
    bad.write_text("robot: {ticks_per_rev: 0}\n")
    with pytest.raises(WorldError, match=r"robot.yaml: 'robot.ticks_per_rev' must be positive"):
        load_robot_file(bad)


def test_segment_heights_follow_segments():
    w = load_world(ROOM)
    for h in (0.0, 0.2, 1.0):
        assert w.segment_heights(h).shape == (len(w.segments(h)),)
        assert np.all(w.segment_heights(h) > h)
    assert sorted(set(w.segment_heights().tolist())) == [0.12, 0.4, 0.72, 0.9, 1.2, 2.5]


def test_scenarios_need_what_they_use(tmp_path):
    from lego_slam.sim.scenarios import make_scenario

    p = tmp_path / "plain.yaml"
    p.write_text(MINIMAL)
    w = load_world(p)
    rng = np.random.default_rng(0)
    with pytest.raises(WorldError, match="needs 'routes"):
        make_scenario(w, "loop", rng)
    with pytest.raises(WorldError, match="unknown scenario 'dance'"):
        make_scenario(w, "dance", rng)
    spin = make_scenario(w, "spin", rng)  # no spin_at: the free spot nearest the centre
    assert np.allclose(spin.start[:2], [1.5, 1.0], atol=0.1)


def test_dictionary_sizes_match_opencv():
    import cv2

    from lego_slam.sim.world import DICTIONARY_SIZES

    for name, n in DICTIONARY_SIZES.items():
        assert cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList.shape[0] == n, name
