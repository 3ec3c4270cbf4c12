"""Named driving scenarios: where the robot starts, what the person at the keyboard does, camera rate.

=========  ==================================================================
name       what
=========  ==================================================================
loop       a 1.5–3 min drive through the world's ``routes.loop`` waypoints
           (straight runs, stops, turns on the spot), back to the start pose
spin       a 380° turn on the spot at ``spin_at`` (the report's best capture)
short      a few seconds: 0.5 m ahead, a quarter turn left (tests, quick looks)
=========  ==================================================================

The ``calibration`` scenario (board images, not a bag) lives in
:mod:`lego_slam.sim.boards`.

Every scenario is checked against the world's walls and obstacles along its
whole way, not only at its waypoints: :func:`make_scenario` refuses one whose
straight leg between two waypoints would bring the robot's footprint
(``RobotParams.footprint_radius``) into a wall or obstacle
(:func:`lego_slam.sim.routecheck.check_route`), naming the leg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import ConfigError, WorldError
from .routecheck import check_route
from .teleop import TeleopConfig, loop_plan, spin_plan
from .world import World

#: every scenario ``lego-slam simulate`` knows (``calibration`` writes images, not a bag)
SCENARIO_NAMES = ("loop", "spin", "short", "calibration")


@dataclass
class Scenario:
    """A resolved scenario.

    Attributes
    ----------
    name : str
    start : (3,) float
        Start pose ``[x, y, yaw]`` of ``base_link`` in ``map``.
    plan : list of tuples
        Teleop actions (:mod:`lego_slam.sim.teleop`).
    camera_fps : float
        Colour frame rate (the bundled-data size budget sets it).
    jpeg_quality : int
    description : str
    """

    name: str
    start: np.ndarray
    plan: list
    camera_fps: float
    jpeg_quality: int
    description: str


def _free_centre(world: World) -> np.ndarray:
    xmin, ymin, xmax, ymax = world.bounds()
    centre = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, 41), np.linspace(ymin, ymax, 41))
    cand = np.column_stack([gx.ravel(), gy.ravel()])
    ok = world.is_free(cand, clearance=0.5)
    if not ok.any():
        raise WorldError(f"{world.path}: no free spot 0.5 m from every wall for the 'spin' scenario")
    cand = cand[ok]
    return cand[np.argmin(np.linalg.norm(cand - centre, axis=1))]


def make_scenario(
    world: World, name: str, rng: np.random.Generator, *, camera_fps: float | None = None
) -> Scenario:
    """Resolve scenario ``name`` in ``world`` (random pauses drawn from ``rng``).

    Raises
    ------
    WorldError
        Unknown scenario, the world lacks what it needs (``routes.loop``), or a leg of
        the route would hit a wall or an obstacle (the message names the leg).
    ConfigError
        ``camera_fps`` is not a finite positive rate (None: the scenario's own rate).
    """
    if camera_fps is not None and not (np.isfinite(camera_fps) and camera_fps > 0):
        raise ConfigError(f"camera_fps must be a finite positive frame rate (Hz), got {camera_fps}")

    def fps(default: float) -> float:
        return default if camera_fps is None else float(camera_fps)

    tp = TeleopConfig.from_robot(world.robot)
    if name == "loop":
        if "loop" not in world.routes:
            raise WorldError(
                f"{world.path}: scenario 'loop' needs 'routes: {{loop: [[x, y], ...]}}' in the world file"
            )
        route = world.routes["loop"]
        check_route(world, "loop", route, world.robot.footprint_radius)
        start = np.array([route[0][0], route[0][1], world.start[2]])
        if np.linalg.norm(route[0] - world.start[:2]) < 1e-6:
            start = world.start.copy()
        plan = loop_plan(route, start[2], rng, tp)
        return Scenario(
            "loop", start, plan, fps(5.0), 60, "drive around the room through routes.loop and back"
        )
    if name == "spin":
        where = world.spin_at if world.spin_at is not None else _free_centre(world)
        check_route(world, "spin", np.array([where, where]), world.robot.footprint_radius)
        start = np.array([where[0], where[1], world.start[2]])
        return Scenario("spin", start, spin_plan(380.0), fps(15.0), 70, "380 deg turn on the spot")
    if name == "short":
        start = world.start.copy()
        ahead = start[:2] + 0.5 * np.array([np.cos(start[2]), np.sin(start[2])])
        check_route(world, "short", np.array([start[:2], ahead]), world.robot.footprint_radius)
        plan = [("pause", 1.0), ("goto", ahead), ("turn_to", start[2] + np.pi / 2), ("pause", 1.0)]
        return Scenario("short", start, plan, fps(5.0), 70, "0.5 m ahead, a quarter turn left")
    raise WorldError(f"unknown scenario {name!r} (known: {', '.join(SCENARIO_NAMES)})")
