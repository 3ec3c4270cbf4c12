"""Whether the robot's body fits along a route: every straight leg against every wall and obstacle.

A waypoint that is clear of the walls says nothing about the way to the next
one: a leg can cut through a wall or a table leg between two clear points.
:func:`check_route` sweeps the robot's footprint (a disc of radius
``RobotParams.footprint_radius`` around ``base_link``) along every leg
``p_k → p_{k+1}`` and measures the exact distance between the leg and every
edge of every wall and obstacle (including the ones too low for the lidar):
a leg closer than the radius, or crossing an edge, is refused with its number,
its end points and what it hits.

Examples
--------
>>> import numpy as np
>>> from lego_slam.core import data
>>> from lego_slam.sim.world import load_world
>>> w = load_world(data.path("worlds/room.yaml"))
>>> check_route(w, "loop", w.routes["loop"], w.robot.footprint_radius)
>>> check_route(w, "demo", np.array([[2.8, 3.4], [3.8, 3.4]]), 0.1)
Traceback (most recent call last):
...
lego_slam.core.errors.WorldError: scenario 'demo': leg 1 (2.80, 3.40) → (3.80, 3.40) crosses wall 'partition' of room.yaml
"""

from __future__ import annotations

import numpy as np

from ..core.errors import WorldError
from .geometry2d import point_segment_distance
from .worldtypes import World

__all__ = ["check_route", "leg_clearance", "named_edges"]


def named_edges(world: World) -> tuple[np.ndarray, list[str]]:
    """Every wall and obstacle edge ``(M, 4)`` (whatever its height) and what it belongs to.

    The names read ``wall 'outer'`` or ``obstacle 'table_leg_1'``.
    """
    rows, names = [], []
    for i, line in enumerate(world.walls):
        label = world.wall_names[i] if i < len(world.wall_names) else str(i)
        rows.append(np.hstack([line[:-1], line[1:]]))
        names += [f"wall {label!r}"] * (len(line) - 1)
    for i, poly in enumerate(world.obstacles):
        label = world.obstacle_names[i] if i < len(world.obstacle_names) else str(i)
        closed = np.vstack([poly, poly[:1]])
        rows.append(np.hstack([closed[:-1], closed[1:]]))
        names += [f"obstacle {label!r}"] * len(poly)
    return (np.vstack(rows) if rows else np.zeros((0, 4))), names


def _crosses(p: np.ndarray, q: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: the segment ``p → q`` and each edge intersect (touching counts)."""
    a, b = edges[:, :2], edges[:, 2:]

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
            w[..., 0] - u[..., 0]
        )

    d1, d2 = orient(a, b, p), orient(a, b, q)
    d3, d4 = orient(p, q, a), orient(p, q, b)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0) & ~((d1 == 0) & (d2 == 0) & (d3 == 0) & (d4 == 0))


def leg_clearance(p: np.ndarray, q: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """``(M,)`` exact distance between the segment ``p → q`` and each edge (0 where they cross).

    Examples
    --------
    >>> leg_clearance(np.array([0.0, 0.0]), np.array([2.0, 0.0]), np.array([[1.0, 0.5, 1.0, 2.0]]))
    array([0.5])
    """
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    e = np.asarray(edges, dtype=float).reshape(-1, 4)
    if len(e) == 0:
        return np.zeros(0)
    leg = np.hstack([p, q])[None, :]
    d = np.minimum.reduce(
        [
            point_segment_distance(p, e)[0],
            point_segment_distance(q, e)[0],
            point_segment_distance(e[:, :2], leg)[:, 0],
            point_segment_distance(e[:, 2:], leg)[:, 0],
        ]
    )
    return np.where(_crosses(p, q, e), 0.0, d)


def check_route(world: World, scenario: str, waypoints: np.ndarray, radius: float) -> None:
    """Refuse a route whose body of ``radius`` metres would touch a wall or obstacle on any leg.

    Parameters
    ----------
    world : World
    scenario : str
        Named in the message.
    waypoints : (K, 2) float
        The route, driven leg by leg in straight lines (turns on the spot at the waypoints).
    radius : float
        The robot's footprint radius, metres.

    Raises
    ------
    WorldError
        ``scenario 'loop': leg 3 (1.00, 2.00) → (4.00, 2.00) crosses wall 'partition' of room.yaml``,
        or ``passes 0.04 m from obstacle 'bin' of room.yaml (footprint radius 0.10 m)``.
    """
    pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    edges, names = named_edges(world)
    where = world.path.name if world.path is not None else (world.name or "the world")
    for k in range(len(pts) - 1):
        p, q = pts[k], pts[k + 1]
        d = leg_clearance(p, q, edges)
        if len(d) == 0 or d.min() >= radius:
            continue
        j = int(np.argmin(d))
        leg = f"leg {k + 1} ({p[0]:.2f}, {p[1]:.2f}) → ({q[0]:.2f}, {q[1]:.2f})"
        if d[j] == 0.0:
            raise WorldError(f"scenario {scenario!r}: {leg} crosses {names[j]} of {where}")
        raise WorldError(
            f"scenario {scenario!r}: {leg} passes {d[j]:.2f} m from {names[j]} of {where} "
            f"(footprint radius {radius:.2f} m)"
        )
