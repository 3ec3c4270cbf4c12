"""What :func:`lego_slam.icp.icp` takes and gives back: :class:`ICPConfig` and :class:`ICPResult`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..core.errors import ConfigError

__all__ = ["ICPConfig", "ICPResult", "IterationState", "METHODS", "CORRESPONDENCES", "ROBUST_KERNELS"]

METHODS = ("p2p", "p2l")
CORRESPONDENCES = ("nn", "unique", "mutual")
ROBUST_KERNELS = ("none", "huber", "cauchy")


@dataclass(frozen=True)
class ICPConfig:
    """Parameters of one scan registration.

    Attributes
    ----------
    method : {"p2p", "p2l"}
        Error metric: point-to-point (closed-form SVD step) or point-to-line
        (Censi's PL-ICP: distance to the line through the target point along
        its normal; Gauss–Newton 3×3 step).
    correspondence : {"nn", "unique", "mutual"}
        ``"nn"``: every source point takes its nearest target point (one-to-many);
        ``"unique"``: each target point keeps only its closest source point
        (one-to-one); ``"mutual"``: the pair must be each other's nearest
        neighbour (one-to-one, stricter, builds a source tree every iteration).
    max_distance : float
        Correspondences longer than this are rejected, metres (``inf``: none).
    trim_fraction : float
        Keep only this share of the shortest correspondences (trimmed ICP;
        1.0 keeps all).
    robust : {"none", "huber", "cauchy"}
        Iteratively re-weighted least squares kernel on the residual.
    robust_scale : float
        Kernel scale, metres.
    max_iterations : int
    eps_translation, eps_rotation : float
        Converged when an update moves less than this (metres, radians).
    eps_error : float
        Also converged when the RMSE changes by less than this between
        iterations (metres; 0 disables).
    min_points : int
        Fewer source/target points raise :class:`~lego_slam.core.errors.RegistrationError`;
        fewer correspondences mark the result degenerate.
    degeneracy_threshold : float
        A result whose constraint-Hessian eigenvalue ratio is below this is
        flagged degenerate.
    degeneracy_remap : bool
        Point-to-line only: every Gauss–Newton step leaves out the directions
        whose eigenvalue ratio (same scaling as ``degeneracy_threshold``) is
        below ``degeneracy_threshold`` (solution remapping), so along them the
        result keeps the initial guess, or follows the prior of
        :func:`~lego_slam.icp.icp` when one is given, instead of drifting on
        noise.  Well-constrained registrations are not affected.
    normal_k : int
        Neighbours for PCA normals of the target.
    normal_radius : float
        Neighbours farther than this are not used for normals, metres.
    normal_flatness : float
        A target normal is used only where its neighbourhood's smaller/larger
        eigenvalue ratio is below this (0.3 suits noisy scans; lower values
        also drop points near corners, which bias noise-free data).
    coarse_stride : int
        Coarse-to-fine: iterate first on every ``coarse_stride``-th source
        point (1 disables; used only for sources of at least
        ``4 · coarse_stride · min_points`` points).
    coarse_eps : float
        Update size (metres, radians) that ends the coarse stage.
    fine_iterations : int
        With coarse-to-fine, at most this many iterations on all points (0: until
        ``eps_translation``/``eps_rotation``); a capped fine stage counts as
        converged when its last update is below ``coarse_eps``.
    compiled_unique : bool
        ``correspondence="unique"`` through the compiled plain loop where numba is
        installed (:mod:`lego_slam.icp.compiled`): the same pairs, the step solved
        from their sums in another order, so one registration agrees with the
        default loop up to rounding.  Off by default: along a whole run such
        differences do not stay small (a scan-to-map odometry voxel-filters its map
        at the estimated poses, so a point can change voxel; a one-to-one pair can
        change hands), and the run becomes a different one.
    """

    method: str = "p2l"
    correspondence: str = "unique"
    max_distance: float = 0.5
    trim_fraction: float = 1.0
    robust: str = "none"
    robust_scale: float = 0.05
    max_iterations: int = 50
    eps_translation: float = 1e-6
    eps_rotation: float = 1e-6
    eps_error: float = 0.0
    min_points: int = 10
    degeneracy_threshold: float = 2e-3
    degeneracy_remap: bool = True
    normal_k: int = 7
    normal_radius: float = 0.5
    normal_flatness: float = 0.3
    coarse_stride: int = 1
    coarse_eps: float = 1e-3
    fine_iterations: int = 0
    compiled_unique: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"ICPConfig.method must be one of {METHODS}, got {self.method!r}")
        if self.correspondence not in CORRESPONDENCES:
            raise ConfigError(
                f"ICPConfig.correspondence must be one of {CORRESPONDENCES}, got {self.correspondence!r}"
            )
        if self.robust not in ROBUST_KERNELS:
            raise ConfigError(f"ICPConfig.robust must be one of {ROBUST_KERNELS}, got {self.robust!r}")
        if not 0.0 < self.trim_fraction <= 1.0:
            raise ConfigError(f"ICPConfig.trim_fraction must be in (0, 1], got {self.trim_fraction}")
        if not self.max_distance > 0:
            raise ConfigError(f"ICPConfig.max_distance must be positive, got {self.max_distance}")
        if self.max_iterations < 1:
            raise ConfigError(f"ICPConfig.max_iterations must be >= 1, got {self.max_iterations}")
        if self.fine_iterations < 0:
            raise ConfigError(f"ICPConfig.fine_iterations must be >= 0, got {self.fine_iterations}")
        if self.coarse_stride < 1:
            raise ConfigError(f"ICPConfig.coarse_stride must be >= 1, got {self.coarse_stride}")
        if self.robust != "none" and not self.robust_scale > 0:
            raise ConfigError(f"ICPConfig.robust_scale must be positive, got {self.robust_scale}")

    def with_(self, **changes) -> ICPConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)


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
    eigenvalues : (3,) float
        Eigenvalues of ``hessian``, ascending (NaN when there were too few correspondences).
    degenerate_directions : (3, k) float
        Unit eigenvectors of ``hessian`` (columns, in ``[dx, dy, ρ·dθ]``, ``ρ``
        the point spread) whose eigenvalue ratio is below
        ``config.degeneracy_threshold``: the motions the scan does not fix
        (``[±1, 0, 0]`` along a corridor on the x axis); ``k = 0`` when none.
    remapped : bool
        The geometry is degenerate and the solution was remapped
        (``config.degeneracy_remap``): along ``degenerate_directions`` the
        result is the initial guess or the prior, along the others the scan's.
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
    eigenvalues: np.ndarray = field(default_factory=lambda: np.full(3, np.nan), repr=False)
    degenerate_directions: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)), repr=False)
    remapped: bool = False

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
