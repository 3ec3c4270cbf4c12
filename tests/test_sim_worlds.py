"""Every bundled world loads, drives its scenarios clear of the walls, and is listed in the README.

The leg-by-leg wall checks of each scenario are in ``tests/test_sim_walls.py`` (also over every
world file); here: what the many-worlds benchmark (``tests/benchmarks/bench_worlds.py``) relies on.
"""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.sim.geometry2d import point_segment_distance
from lego_slam.sim.routecheck import check_route
from lego_slam.sim.scenarios import make_scenario
from lego_slam.sim.world import load_world

WORLDS = sorted(p.stem for p in data.path("worlds").glob("*.yaml"))


def _world(name):
    return load_world(data.path(f"worlds/{name}.yaml"))


def test_the_benchmark_has_worlds_unlike_the_room():
    assert {"room", "long_corridor", "three_rooms", "lab"} <= set(WORLDS)


@pytest.mark.parametrize("name", WORLDS)
def test_the_world_loads_and_its_loop_is_a_loop_the_robot_fits_along(name):
    world = _world(name)
    route = world.routes["loop"]
    assert world.name == name
    assert len(route) >= 3 and np.allclose(route[0], route[-1])  # back to where it started
    assert np.allclose(route[0], world.start[:2])
    check_route(world, "loop", route, world.robot.footprint_radius)  # raises naming the leg
    for scenario in ("loop", "spin", "short"):
        sc = make_scenario(world, scenario, np.random.default_rng(0))
        assert sc.plan and world.is_free(sc.start[:2], clearance=world.robot.footprint_radius).all()


#: room.yaml's marker 33 (centre x = 3.25 on the y = 4 wall) is half behind the partition at x = 3.3
OVERLAPPING = {"room": "marker 33 of room.yaml overlaps the partition"}


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=OVERLAPPING[n])) if n in OVERLAPPING else n
     for n in WORLDS],
)  # fmt: skip
def test_every_marker_is_unique_and_faces_into_the_world(name):
    # in front of a marker may stand an obstacle (a radiator, a toolbox), never another wall
    world = _world(name)
    ids = [m.id for m in world.markers]
    assert len(ids) >= 10 and len(set(ids)) == len(ids)
    walls = np.vstack([np.hstack([w[:-1], w[1:]]) for w in world.walls])
    xmin, ymin, xmax, ymax = world.bounds()
    for m in world.markers:
        front = (m.T_map_marker @ np.array([0.0, 0.0, 0.1, 1.0]))[:2]  # 10 cm out of the wall
        assert xmin < front[0] < xmax and ymin < front[1] < ymax, m.id
        assert point_segment_distance(front, walls)[0].min() > 0.09, m.id


@pytest.mark.parametrize("name", WORLDS)
def test_the_readme_lists_the_world(name):
    assert f"`{name}.yaml`" in data.path("worlds/README.md").read_text()
