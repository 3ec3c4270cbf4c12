"""Simulated pose graphs with known truth: a Manhattan-world walk and false loop closures.

The walk follows Olson, Leonard and Teller's Manhattan world (ICRA 2006, the
M3500 data set): the robot moves one grid step at a time and turns by ±90° at
random, inside a bounded square; every return to a visited grid point can
yield a loop closure.  Odometry and loop measurements carry Gaussian noise
drawn from their stated covariances, so the information matrices are exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lego_slam.core.geometry import compose, relative

from .graph import PoseGraph, information_from_covariance

__all__ = ["FalseLoopConfig", "ManhattanConfig", "add_false_loops", "manhattan_graph"]

FloatArray = NDArray[np.float64]


def _noisy(z: FloatArray, cov: FloatArray, rng: np.random.Generator) -> FloatArray:
    return compose(z, rng.multivariate_normal(np.zeros(3), cov))


@dataclass(frozen=True)
class ManhattanConfig:
    """The simulated world and sensors of :func:`manhattan_graph`.

    Attributes
    ----------
    grid : int
        The walk stays on ``grid × grid`` points spaced ``step`` metres apart.
    step : float
        Metres between grid points.
    turn_probability : float
        Chance of turning left or right (half each) at a grid point.
    odometry_sigma, loop_sigma : (3,) float
        Standard deviations of ``[dx, dy, dyaw]`` noise (metres, radians).
    loop_probability : float
        Chance that a revisit of an earlier node's grid point (at least
        ``min_index_gap`` nodes back) yields a loop edge, at most
        ``max_loops_per_node`` per node.
    max_loops_per_node, min_index_gap : int
    """

    grid: int = 10
    step: float = 1.0
    turn_probability: float = 0.3
    odometry_sigma: tuple[float, float, float] = (0.05, 0.02, 0.01)
    loop_sigma: tuple[float, float, float] = (0.05, 0.05, 0.01)
    loop_probability: float = 0.5
    max_loops_per_node: int = 2
    min_index_gap: int = 10


@dataclass(frozen=True)
class FalseLoopConfig:
    """The wrong loop closures of :func:`add_false_loops`.

    Attributes
    ----------
    min_index_gap : int
        Smallest ``j - i`` of a false pair.
    max_offset : float
        The claimed translation lies within ``±max_offset`` metres in x and y.
    """

    min_index_gap: int = 50
    max_offset: float = 2.0


def manhattan_graph(
    n_nodes: int, rng: np.random.Generator, config: ManhattanConfig | None = None
) -> tuple[PoseGraph, FloatArray]:
    """A Manhattan-world pose graph and its true poses.

    Parameters
    ----------
    n_nodes : int
        Number of poses.
    rng : numpy.random.Generator
        Source of every random choice (walk, loop selection, noise).
    config : ManhattanConfig, optional
        Grid, turns, noise and loop closures (default :class:`ManhattanConfig`).

    Returns
    -------
    graph : PoseGraph
        Nodes initialised by composing the noisy odometry (dead reckoning),
        node 0 fixed at the true start; odometry and loop edges with their
        exact information matrices.
    truth : (N, 3) float
        True poses ``[x, y, yaw]``.
    """
    cfg = config or ManhattanConfig()
    grid, step, turn_probability = cfg.grid, cfg.step, cfg.turn_probability
    truth = np.zeros((n_nodes, 3))
    cell = np.zeros(2, dtype=int)
    heading = 0  # multiples of 90 degrees
    moves = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])
    for k in range(1, n_nodes):
        u = rng.random()
        if u < turn_probability / 2:
            heading += 1
        elif u < turn_probability:
            heading -= 1
        for _ in range(4):  # turn left until the next point is inside the grid
            nxt = cell + moves[heading % 4]
            if np.all((nxt >= 0) & (nxt < grid)):
                break
            heading += 1
        cell = nxt
        truth[k] = [cell[0] * step, cell[1] * step, np.arctan2(*moves[heading % 4][::-1])]
    cov_o = np.diag(np.square(cfg.odometry_sigma))
    cov_l = np.diag(np.square(cfg.loop_sigma))
    info_o, info_l = information_from_covariance(cov_o), information_from_covariance(cov_l)
    g = PoseGraph()
    g.add_node(truth[0], fixed=True)
    visits: dict[tuple[int, int], list[int]] = {}
    for k in range(n_nodes):
        key = (round(truth[k, 0] / step), round(truth[k, 1] / step))
        if k > 0:
            z = _noisy(relative(truth[k - 1], truth[k]), cov_o, rng)
            g.add_node(compose(g.poses_list[k - 1], z))
            g.add_odometry_edge(k - 1, k, z, info_o)
            earlier = [i for i in visits.get(key, []) if k - i >= cfg.min_index_gap]
            chosen = [i for i in earlier if rng.random() < cfg.loop_probability][-cfg.max_loops_per_node :]
            for i in chosen:
                g.add_loop_edge(i, k, _noisy(relative(truth[i], truth[k]), cov_l, rng), info_l)
        visits.setdefault(key, []).append(k)
    return g, truth


def add_false_loops(
    graph: PoseGraph,
    n: int,
    rng: np.random.Generator,
    *,
    truth: FloatArray | None = None,
    information: FloatArray | None = None,
    config: FalseLoopConfig | None = None,
) -> list[int]:
    """Add ``n`` wrong loop closures between random distant nodes; return their edge indices.

    Each false edge claims a random relative pose (translation within
    ``±config.max_offset`` metres, any heading) between nodes at least
    ``config.min_index_gap`` apart, with the information of a good loop
    closure (``information``, default that of the graph's first loop edge), the
    way a scan matcher fooled by a repetitive corridor reports one.  With
    ``truth`` given, pairs whose true relative pose happens to lie within 0.5 m
    of the claim are redrawn, so every added edge is genuinely wrong.
    """
    cfg = config or FalseLoopConfig()
    max_offset = cfg.max_offset
    if information is None:
        loops = [e for e in graph.edges if e.kind == "loop"]
        information = loops[0].information if loops else np.diag([400.0, 400.0, 1e4])
    added: list[int] = []
    while len(added) < n:
        i, j = sorted(rng.choice(graph.n_nodes, 2, replace=False).tolist())
        if j - i < cfg.min_index_gap:
            continue
        z = np.array([*rng.uniform(-max_offset, max_offset, 2), rng.uniform(-np.pi, np.pi)])
        if truth is not None and np.hypot(*(relative(truth[i], truth[j])[:2] - z[:2])) < 0.5:
            continue
        added.append(graph.add_loop_edge(i, j, z, information))
    return added
