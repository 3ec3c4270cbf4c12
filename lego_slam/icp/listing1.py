"""The report's Listing 1, written to be read: one ICP step by SVD, and the loop around it.

This is the teaching version (day 2 and 3 of the report).  It is correct but
deliberately plain: brute-force or KD-tree nearest neighbours, every
correspondence kept, no rejection, no weights.  The production matcher is
:func:`lego_slam.icp.icp`.

Conventions
-----------
``src`` (P) is the new scan Sₙ, ``dst`` (Q) the previous scan Sₙ₋₁, both
``(N, 2)`` points in metres.  ICP looks for the rotation ``R`` and translation
``t`` that move ``src`` onto ``dst``: ``q ≈ R p + t``.  The transform returned
therefore maps source-frame points into the target frame, i.e. it is the pose
of the new scan in the frame of the previous one.

The SVD step (Arun, Huang & Blostein 1987)::

    p̄ = mean(P),  q̄ = mean(Q)
    H = Σ (p − p̄)(q − q̄)ᵀ          (2×2 cross-covariance)
    U S Vh = svd(H)
    R = Vhᵀ Uᵀ                      (det(R) = −1 → flip the last column of V)
    t = q̄ − R p̄

Examples
--------
>>> import numpy as np
>>> p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
>>> R, t = best_fit_transform(p, p + [0.5, -1.0])
>>> np.allclose(R, np.eye(2)), np.round(t, 9).tolist()
(True, [0.5, -1.0])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ..core.errors import RegistrationError

__all__ = ["nearest_neighbours_brute", "nearest_neighbours_kdtree", "best_fit_transform", "icp_listing1"]


def nearest_neighbours_brute(src: ArrayLike, dst: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """For every source point the nearest target point, by trying them all (O(N·M)).

    This is what the report started with on day 2, one point at a time.

    Returns
    -------
    distances : (N,) float
        Metres.
    indices : (N,) int
        Row of ``dst`` nearest to each row of ``src``.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    indices = np.empty(len(src), dtype=np.intp)
    distances = np.empty(len(src))
    for i, p in enumerate(src):
        best_j, best_d2 = -1, np.inf
        for j, q in enumerate(dst):
            d2 = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2
            if d2 < best_d2:
                best_j, best_d2 = j, d2
        indices[i] = best_j
        distances[i] = np.sqrt(best_d2)
    return distances, indices


def nearest_neighbours_kdtree(src: ArrayLike, dst: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The same answer as :func:`nearest_neighbours_brute` from a KD-tree (day 3)."""
    distances, indices = cKDTree(np.asarray(dst, dtype=float)).query(np.asarray(src, dtype=float))
    return distances, indices


def best_fit_transform(p: ArrayLike, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation ``R (2, 2)`` and translation ``t (2,)`` with ``q ≈ R p + t``.

    Parameters
    ----------
    p, q : (N, 2) float
        Corresponding points: row ``i`` of ``p`` belongs to row ``i`` of ``q``.
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    mean_p = p.mean(axis=0)
    mean_q = q.mean(axis=0)
    H = (p - mean_p).T @ (q - mean_q)  # cross-covariance, 2x2
    U, _, Vh = np.linalg.svd(H)
    R = Vh.T @ U.T
    if np.linalg.det(R) < 0:  # a reflection, not a rotation: flip the weakest axis
        Vh[-1, :] *= -1.0
        R = Vh.T @ U.T
    t = mean_q - R @ mean_p
    return R, t


@dataclass
class Listing1Result:
    """Outcome of :func:`icp_listing1`.

    Attributes
    ----------
    T : (3, 3) float
        Homogeneous SE(2) transform moving ``src`` onto ``dst``.
    iterations : int
    errors : list of float
        Mean nearest-neighbour distance (metres) at the start of each iteration.
    history : list of (3, 3) float
        The accumulated transform after each iteration.
    """

    T: np.ndarray
    iterations: int
    errors: list[float] = field(default_factory=list)
    history: list[np.ndarray] = field(default_factory=list)

    @property
    def pose(self) -> np.ndarray:
        """``[dx, dy, yaw]`` of the transform."""
        return np.array([self.T[0, 2], self.T[1, 2], np.arctan2(self.T[1, 0], self.T[0, 0])])


def icp_listing1(
    src: ArrayLike,
    dst: ArrayLike,
    *,
    max_iterations: int = 50,
    tolerance: float = 1e-10,
    neighbours: str = "kdtree",
) -> Listing1Result:
    """Plain ICP: match every source point to its nearest target point, fit by SVD, repeat.

    Parameters
    ----------
    src : (N, 2) float
        New scan Sₙ (moved).
    dst : (M, 2) float
        Previous scan Sₙ₋₁ (fixed).
    max_iterations : int
    tolerance : float
        Stop when the mean error changes by less than this (metres).
    neighbours : {"kdtree", "brute"}
        How nearest neighbours are found.

    Returns
    -------
    Listing1Result
        ``T`` maps source points into the target frame.
    """
    src = np.asarray(src, dtype=float).reshape(-1, 2)
    dst = np.asarray(dst, dtype=float).reshape(-1, 2)
    if len(src) < 3 or len(dst) < 3:
        raise RegistrationError(f"ICP needs at least 3 points per scan, got {len(src)} and {len(dst)}")
    if neighbours == "kdtree":
        tree = cKDTree(dst)

        def find(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return tree.query(p)
    elif neighbours == "brute":

        def find(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return nearest_neighbours_brute(p, dst)
    else:
        raise ValueError(f"neighbours must be 'kdtree' or 'brute', got {neighbours!r}")

    T = np.eye(3)
    moved = src.copy()
    prev_error = np.inf
    result = Listing1Result(T=T, iterations=0)
    for it in range(1, max_iterations + 1):
        distances, idx = find(moved)
        R, t = best_fit_transform(moved, dst[idx])
        step = np.eye(3)
        step[:2, :2], step[:2, 2] = R, t
        T = step @ T
        moved = src @ T[:2, :2].T + T[:2, 2]
        error = float(distances.mean())
        result.errors.append(error)
        result.history.append(T.copy())
        result.iterations = it
        if abs(prev_error - error) < tolerance:
            break
        prev_error = error
    result.T = T
    return result
