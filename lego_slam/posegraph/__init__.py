"""Pose-graph SLAM back end: SE(2) graphs, g2o files, robust sparse optimisation, loop closures.

* :mod:`lego_slam.posegraph.graph` — :class:`PoseGraph` (nodes, odometry and loop
  edges with 3×3 information matrices, fixed nodes).
* :mod:`lego_slam.posegraph.g2o` — ``VERTEX_SE2`` / ``EDGE_SE2`` / ``FIX`` import and export.
* :mod:`lego_slam.posegraph.kernels` — Huber, Cauchy and DCS robust kernels.
* :mod:`lego_slam.posegraph.linearize`, :mod:`lego_slam.posegraph.normal_equations` — edge errors,
  analytic Jacobians, the sparse normal equations.
* :mod:`lego_slam.posegraph.optimize` — sparse dogleg / Gauss–Newton / Levenberg–Marquardt.
* :mod:`lego_slam.posegraph.keyframes` — keyframe selection, odometry-chain graphs.
* :mod:`lego_slam.posegraph.loop_closure` — proximity candidates and matcher verification.
* :mod:`lego_slam.posegraph.slam` — keyframe SLAM: ICP edges, incremental loop closing.
* :mod:`lego_slam.posegraph.synthetic` — Manhattan-world graphs with truth, false loop closures.

Examples
--------
>>> import numpy as np
>>> from lego_slam.posegraph import optimize
>>> from lego_slam.posegraph.synthetic import ManhattanConfig, manhattan_graph
>>> graph, truth = manhattan_graph(100, np.random.default_rng(0), ManhattanConfig(grid=4))
>>> result = optimize(graph, kernel="dcs")
>>> def worst(poses):  # largest position error against the truth, metres
...     return float(np.abs(poses[:, :2] - truth[:, :2]).max())
>>> result.converged, worst(graph.poses) > 0.5, worst(result.poses) < 0.15
(True, True, True)
"""

from .g2o import format_g2o, read_g2o, write_g2o
from .graph import Edge, PoseGraph, PoseGraphError, information_from_covariance
from .kernels import KERNELS, kernel_cost, kernel_weight
from .keyframes import chain_graph, select_keyframes
from .linearize import linearize
from .loop_closure import (
    LoopClosure,
    LoopMatchConfig,
    LoopSearchConfig,
    add_loop_closures,
    icp_matcher,
    proximity_candidates,
    verify_candidates,
)
from .optimize import OptimizationResult, OptimizerConfig, optimize

__all__ = [
    "KERNELS",
    "Edge",
    "LoopClosure",
    "LoopMatchConfig",
    "LoopSearchConfig",
    "OptimizationResult",
    "OptimizerConfig",
    "PoseGraph",
    "PoseGraphError",
    "add_loop_closures",
    "chain_graph",
    "format_g2o",
    "icp_matcher",
    "information_from_covariance",
    "kernel_cost",
    "kernel_weight",
    "linearize",
    "optimize",
    "proximity_candidates",
    "read_g2o",
    "select_keyframes",
    "verify_candidates",
    "write_g2o",
]
