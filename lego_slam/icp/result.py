"""What a registration returns: the transform, its quality, its uncertainty, its history."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import ICPConfig

__all__ = ["IterationState", "ICPResult"]


@dataclass
class IterationState:
    """One ICP iteration, for plots and animations.

    Attributes
    ----------
    T : (3, 3) float
        Accumulated transform (source → target frame) *before* this iteration's update.
    src_idx, dst_idx : (K,) int
        The correspondences used: source row ``src_idx[k]`` matched to target row ``dst_idx[k]``.
    rmse : float
        Root-mean-square residual of those correspondences, metres.
    n_candidates : int
        Correspondences found inside ``max_distance`` before one-to-one filtering and trimming.
    """

    T: np.ndarray
    src_idx: np.ndarray
    dst_idx: np.ndarray
    rmse: float
    n_candidates: int


@dataclass
class ICPResult:
    """Outcome of :func:`lego_slam.icp.icp`.

    Attributes
    ----------
    T : (3, 3) float
        Homogeneous SE(2) transform that maps source points into the target
        frame (the pose of the source scan in the target scan's frame).
    iterations : int
        Iterations carried out.
    converged : bool
        The update fell below ``eps_translation`` / ``eps_rotation`` (or the
        error stopped changing) before ``max_iterations``.
    rmse : float
        Root-mean-square residual (metres) of the inlier correspondences at
        ``T``: point distances for point-to-point, distances to the target's
        lines for point-to-line.
    inlier_fraction : float
        Share of source points with an accepted correspondence at ``T``.
    n_inliers : int
    covariance : (3, 3) float
        Covariance of ``[dx, dy, yaw]`` (m², m·rad, rad²): residual variance
        times the inverse Gauss–Newton Hessian of the error metric.
    hessian : (3, 3) float
        Point-to-line constraint Hessian ``JᵀJ`` at ``T``, rotation column
        scaled by the point spread (so its eigenvalues share units).
    condition : float
        Smallest over largest eigenvalue of ``hessian``: near zero when the
        geometry does not fix every direction (a featureless corridor).
    degenerate : bool
        ``condition`` below ``config.degeneracy_threshold``, or too few correspondences.
    reason : str
        Why the result should not be trusted (empty when it can be).
    config : ICPConfig
        Parameters that produced the result.
    history : list of IterationState or None
        Per-iteration states when requested (``history=True``).
    """

    T: np.ndarray
    iterations: int
    converged: bool
    rmse: float
    inlier_fraction: float
    n_inliers: int
    covariance: np.ndarray
    hessian: np.ndarray
    condition: float
    degenerate: bool
    reason: str
    config: ICPConfig = field(repr=False)
    history: list[IterationState] | None = field(default=None, repr=False)

    @property
    def pose(self) -> np.ndarray:
        """``[dx, dy, yaw]`` (metres, metres, radians) of :attr:`T`."""
        return np.array([self.T[0, 2], self.T[1, 2], np.arctan2(self.T[1, 0], self.T[0, 0])])

    @property
    def dx(self) -> float:
        return float(self.T[0, 2])

    @property
    def dy(self) -> float:
        return float(self.T[1, 2])

    @property
    def yaw(self) -> float:
        return float(np.arctan2(self.T[1, 0], self.T[0, 0]))

    @property
    def ok(self) -> bool:
        """Converged, not degenerate and nothing else wrong."""
        return self.converged and not self.degenerate and not self.reason

    def transform(self, points: np.ndarray) -> np.ndarray:
        """Map source-frame points ``(N, 2)`` into the target frame."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        return pts @ self.T[:2, :2].T + self.T[:2, 2]
