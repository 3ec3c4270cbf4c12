"""Scan registration: the report's Listing 1, a production ICP, and lidar odometry.

* :mod:`lego_slam.icp.listing1` — the teaching version (means, cross-covariance,
  SVD, brute-force or KD-tree neighbours).
* :mod:`lego_slam.icp.core` — :func:`icp` with one-to-one correspondences,
  rejection, point-to-line, robust weights, covariance and degeneracy checks.
* :mod:`lego_slam.icp.odometry` — scan-to-scan and scan-to-map lidar odometry
  over a whole recording.

Convention everywhere: ``source`` is the new scan Sₙ, ``target`` the previous
scan Sₙ₋₁ (or a local map); the returned transform maps source points into the
target frame.
"""

from .config import ICPConfig
from .core import ICPTarget, as_transform, icp, p2p_step
from .listing1 import best_fit_transform, icp_listing1, nearest_neighbours_brute, nearest_neighbours_kdtree
from .result import ICPResult, IterationState

__all__ = [
    "ICPConfig",
    "ICPResult",
    "ICPTarget",
    "IterationState",
    "as_transform",
    "best_fit_transform",
    "icp",
    "icp_listing1",
    "nearest_neighbours_brute",
    "nearest_neighbours_kdtree",
    "p2p_step",
]
