"""Scan registration: the report's Listing 1, a production ICP, and lidar odometry.

* :mod:`lego_slam.icp.listing1` — the teaching version (means, cross-covariance,
  SVD, brute-force or KD-tree neighbours).
* :mod:`lego_slam.icp.core` — :func:`icp`: the loop, with one-to-one correspondences,
  rejection, point-to-line, robust weights, covariance and degeneracy checks.
* :mod:`lego_slam.icp.steps` — one least-squares update (point-to-point, point-to-line).
* :mod:`lego_slam.icp.config` — what ICP takes (:class:`ICPConfig`) and returns (:class:`ICPResult`).
* :mod:`lego_slam.icp.scan` — laser scans → 2D points: beam filtering, the mount, downsampling, normals.
* :mod:`lego_slam.icp.odometry` — scan-to-scan and scan-to-map lidar odometry
  over a whole recording.

Convention everywhere: ``source`` is the new scan Sₙ, ``target`` the previous
scan Sₙ₋₁ (or a local map); the returned transform maps source points into the
target frame.
"""

from .config import ICPConfig, ICPResult, IterationState
from .core import ICPTarget, as_transform, icp
from .listing1 import best_fit_transform, icp_listing1, nearest_neighbours_brute, nearest_neighbours_kdtree
from .steps import p2p_step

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
