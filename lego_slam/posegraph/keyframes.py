"""Keyframe selection and the odometry chain of a pose graph.

A pose graph does not need every scan: a new keyframe starts when the robot
has moved or turned enough since the last one (or after a time limit), which
keeps the graph small while consecutive keyframes still overlap for scan
matching.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lego_slam.core.geometry import relative

from .graph import PoseGraph, PoseGraphError

__all__ = ["chain_graph", "select_keyframes"]


def select_keyframes(
    poses: ArrayLike,
    *,
    min_distance: float = 0.3,
    min_rotation: float = np.deg2rad(15.0),
    stamps: ArrayLike | None = None,
    max_interval: float | None = None,
    include_last: bool = True,
) -> NDArray[np.int64]:
    """Indices of keyframes along a trajectory.

    Parameters
    ----------
    poses : (N, 3) float
        Pose estimates ``[x, y, yaw]`` (e.g. odometry or ICP odometry), metres / radians.
    min_distance : float
        A new keyframe once the robot is this far (metres) from the last keyframe...
    min_rotation : float
        ...or has turned this much (radians) since it...
    stamps : (N,) float, optional
        ...or, with ``max_interval``, this many seconds have passed.
    include_last : bool
        Always end with the last pose.

    Returns
    -------
    (K,) int
        Increasing indices, starting with 0.

    Examples
    --------
    >>> p = np.c_[np.linspace(0, 1, 11), np.zeros(11), np.zeros(11)]
    >>> select_keyframes(p, min_distance=0.3).tolist()
    [0, 3, 6, 9, 10]
    """
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise PoseGraphError(f"poses must have shape (N, 3) with N >= 1, got {p.shape}")
    t = None if stamps is None or max_interval is None else np.asarray(stamps, dtype=float)
    if t is not None and t.shape != (len(p),):
        raise PoseGraphError(f"stamps must have shape ({len(p)},), got {t.shape}")
    keys = [0]
    for k in range(1, len(p)):
        d = relative(p[keys[-1]], p[k])
        if (
            np.hypot(d[0], d[1]) >= min_distance - 1e-12
            or abs(d[2]) >= min_rotation - 1e-12
            or (t is not None and t[k] - t[keys[-1]] >= max_interval)
        ):
            keys.append(k)
    if include_last and keys[-1] != len(p) - 1:
        keys.append(len(p) - 1)
    return np.asarray(keys, dtype=np.int64)


def chain_graph(
    poses: ArrayLike,
    *,
    information: ArrayLike | None = None,
    covariances: Sequence[ArrayLike] | None = None,
    stamps: ArrayLike | None = None,
    scan_indices: ArrayLike | None = None,
) -> PoseGraph:
    """A pose graph whose nodes are ``poses`` linked in order by odometry edges.

    Parameters
    ----------
    poses : (K, 3) float
        Keyframe pose estimates; edge ``k → k+1`` measures ``inverse(p_k) ⊕ p_{k+1}``.
    information : (3, 3) float, optional
        Information of every edge (identity by default)...
    covariances : sequence of (K - 1) (3, 3) float, optional
        ...or one covariance per edge (e.g. each ICP result's ``covariance``).
    stamps, scan_indices : (K,), optional
        Stored on the nodes.

    Returns
    -------
    PoseGraph
        Node 0 fixed.
    """
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise PoseGraphError(f"poses must have shape (K, 3) with K >= 1, got {p.shape}")
    if covariances is not None and len(covariances) != len(p) - 1:
        raise PoseGraphError(f"need {len(p) - 1} covariances (one per edge), got {len(covariances)}")
    g = PoseGraph()
    for k in range(len(p)):
        g.add_node(
            p[k],
            stamp=None if stamps is None else float(np.asarray(stamps)[k]),
            scan_index=None if scan_indices is None else int(np.asarray(scan_indices)[k]),
            fixed=k == 0,
        )
    z = relative(p[:-1], p[1:])
    for k in range(len(p) - 1):
        if covariances is not None:
            g.add_odometry_edge(k, k + 1, z[k], covariance=covariances[k])
        else:
            g.add_odometry_edge(k, k + 1, z[k], information)
    return g
