"""The simulator respects walls along the whole route, not only at the waypoints."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.cli import main as cli_main
from lego_slam.core import data
from lego_slam.core.errors import WorldError
from lego_slam.sim.geometry2d import point_segment_distance
from lego_slam.sim.routecheck import check_route, leg_clearance, named_edges
from lego_slam.sim.scenarios import SCENARIO_NAMES, make_scenario
from lego_slam.sim.world import load_world

WORLDS = sorted(p.name for p in data.path("worlds").glob("*.yaml"))
DRIVEN = [s for s in SCENARIO_NAMES if s != "calibration"]  # calibration writes images, it does not drive

#: a 4 x 3 m room with a wall across the middle (a door at the top) and a box
ROOM = """
name: walled
start: [0.5, 0.5, 0.0]
routes:
  loop: {route}
walls:
  - {{name: outer, closed: true, points: [[0, 0], [4, 0], [4, 3], [0, 3]]}}
  - {{name: middle, points: [[2, 0], [2, 2.2]]}}
obstacles:
  - {{name: crate, box: {{center: [1.0, 2.0], size: [0.4, 0.4]}}}}
"""


def _world(tmp_path, route):
    p = tmp_path / "walled.yaml"
    p.write_text(ROOM.format(route=route))
    return load_world(p)


@pytest.mark.parametrize("world_name", WORLDS)
@pytest.mark.parametrize("scenario", DRIVEN)
def test_every_bundled_scenario_keeps_the_robot_clear_of_every_wall(world_name, scenario):
    world = load_world(data.path(f"worlds/{world_name}"))
    sc = make_scenario(world, scenario, np.random.default_rng(0))  # refuses a leg into a wall
    radius = world.robot.footprint_radius
    edges, _ = named_edges(world)
    goals = [np.asarray(a, dtype=float) for kind, a in sc.plan if kind == "goto"]
    points = [sc.start[:2], *goals]
    for p, q in zip(points[:-1], points[1:]):  # the legs the teleop driver drives, checked again here
        assert leg_clearance(p, q, edges).min() >= radius
    assert point_segment_distance(sc.start[:2], edges).min() >= radius


@pytest.mark.parametrize("bag", ["room_loop", "room_spin"])
def test_the_bundled_drives_kept_the_footprint_off_the_walls(bag):
    from lego_slam.io import open_recording

    world = load_world(data.path("worlds/room.yaml"))
    edges, _ = named_edges(world)
    gt = open_recording(data.path(f"bags/{bag}")).ground_truth
    assert point_segment_distance(gt.positions[:, :2], edges).min() > world.robot.footprint_radius


def test_a_leg_through_a_wall_is_refused_naming_the_leg_and_the_wall(tmp_path):
    # every waypoint is clear of the walls; the second leg goes straight through the middle wall
    world = _world(tmp_path, "[[0.5, 0.5], [1.5, 1.0], [3.0, 1.0], [3.0, 2.6], [0.5, 0.5]]")
    with pytest.raises(WorldError) as info:
        make_scenario(world, "loop", np.random.default_rng(0))
    assert str(info.value) == (
        "scenario 'loop': leg 2 (1.50, 1.00) → (3.00, 1.00) crosses wall 'middle' of walled.yaml"
    )


def test_a_leg_that_grazes_an_obstacle_is_refused_with_the_distance(tmp_path):
    # passes 0.05 m beside the crate (its edge at x = 0.8): closer than the 0.1 m footprint
    world = _world(tmp_path, "[[0.5, 0.5], [0.75, 0.5], [0.75, 2.6], [0.5, 0.5]]")
    with pytest.raises(WorldError, match=r"leg 2 \(0\.75, 0\.50\) → \(0\.75, 2\.60\) passes 0\.05 m from "
                       r"obstacle 'crate' of walled\.yaml \(footprint radius 0\.10 m\)"):  # fmt: skip
        make_scenario(world, "loop", np.random.default_rng(0))
    check_route(world, "loop", world.routes["loop"], 0.04)  # a thinner robot fits


def test_a_route_through_the_door_is_accepted(tmp_path):
    with pytest.raises(
        WorldError, match="leg 1 .* crosses obstacle 'crate'"
    ):  # not diagonally across the crate
        make_scenario(
            _world(tmp_path, "[[0.5, 0.5], [1.5, 2.6], [0.5, 0.5]]"), "loop", np.random.default_rng(0)
        )
    world = _world(
        tmp_path, "[[0.5, 0.5], [0.5, 2.6], [3.0, 2.6], [3.0, 0.5], [3.0, 2.6], [0.5, 2.6], [0.5, 0.5]]"
    )
    sc = make_scenario(world, "loop", np.random.default_rng(0))
    assert sum(kind == "goto" for kind, _ in sc.plan) == 6


def test_the_short_scenario_facing_a_wall_is_refused(tmp_path):
    p = tmp_path / "facing.yaml"
    p.write_text(ROOM.format(route="[[0.5, 0.5], [1.0, 0.5]]").replace("[0.5, 0.5, 0.0]", "[1.7, 1.0, 0.0]"))
    with pytest.raises(WorldError, match=r"scenario 'short': leg 1 \(1\.70, 1\.00\) → \(2\.20, 1\.00\) crosses "
                       "wall 'middle'"):  # fmt: skip
        make_scenario(load_world(p), "short", np.random.default_rng(0))


def test_the_segment_distance_is_exact():
    edges = np.array([[1.0, -1.0, 1.0, 1.0], [3.0, 0.5, 4.0, 0.5], [0.0, 0.0, 2.0, 0.0]])
    d = leg_clearance(np.array([0.0, 0.2]), np.array([2.0, 0.2]), edges)
    np.testing.assert_allclose(d, [0.0, np.hypot(1.0, 0.3), 0.2])  # crossing, beyond the end, parallel
    assert leg_clearance(np.zeros(2), np.ones(2), np.zeros((0, 4))).shape == (0,)


def test_simulate_refuses_a_scenario_through_a_wall_in_one_line(tmp_path, capsys):
    world = _world(tmp_path, "[[0.5, 0.5], [3.0, 0.5], [0.5, 0.5]]")
    out = tmp_path / "bag"
    rc = cli_main(
        ["simulate", "--scenario", "loop", "--world", str(world.path), "--out", str(out), "--quiet"]
    )
    assert rc == 2 and not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "lego-slam simulate: error: scenario 'loop': leg 1 (0.50, 0.50) → (3.00, 0.50) crosses wall 'middle' "
        "of walled.yaml"
    ]
