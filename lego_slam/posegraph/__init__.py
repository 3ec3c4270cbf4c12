"""Pose-graph SLAM back end: SE(2) graphs, g2o files, robust sparse optimisation, loop closures.

* :mod:`lego_slam.posegraph.graph` — :class:`PoseGraph` (nodes, odometry and loop
  edges with 3×3 information matrices, fixed nodes).
* :mod:`lego_slam.posegraph.g2o` — ``VERTEX_SE2`` / ``EDGE_SE2`` / ``FIX`` import and export.
* :mod:`lego_slam.posegraph.kernels` — Huber, Cauchy and DCS robust kernels.
* :mod:`lego_slam.posegraph.optimize` — sparse Gauss–Newton / Levenberg–Marquardt.
"""

from .g2o import format_g2o, read_g2o, write_g2o
from .graph import Edge, PoseGraph, PoseGraphError, information_from_covariance
from .kernels import KERNELS, kernel_cost, kernel_weight
from .optimize import OptimizationResult, OptimizerParams, linearize, optimize

__all__ = [
    "KERNELS",
    "Edge",
    "OptimizationResult",
    "OptimizerParams",
    "PoseGraph",
    "PoseGraphError",
    "format_g2o",
    "information_from_covariance",
    "kernel_cost",
    "kernel_weight",
    "linearize",
    "optimize",
    "read_g2o",
    "write_g2o",
]
