"""Time association: pair the poses of an estimate with the poses of a reference.

Two trajectories rarely share their stamps (odometry at 50 Hz, ICP at 10 Hz,
ground truth at the simulator's rate).  Before any metric, every estimated
pose gets a reference pose at (nearly) the same time, either

* ``"nearest"``: the reference pose closest in time, kept only when it lies
  within ``max_dt`` seconds.  Like evo's ``associate_trajectories``, the
  search starts from the trajectory with fewer poses, so none of the sparser
  trajectory's poses is lost; ties go to the earlier stamp; or
* ``"interpolate"``: the reference interpolated (linear position, slerp
  rotation) at the estimate's stamps, for stamps inside the reference's span
  whose bracketing reference poses are at most ``max_gap`` seconds apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import TrajectoryError
from ..core.trajectory import Trajectory

METHODS = ("nearest", "interpolate")


@dataclass(frozen=True)
class AssociationConfig:
    """How :func:`associate` pairs estimate and reference poses in time.

    Attributes
    ----------
    method : {"interpolate", "nearest"}
        Interpolate the reference at the estimate's stamps, or take the nearest pose.
    max_dt : float
        Seconds: largest stamp difference of a nearest-neighbour pair.
    max_gap : float
        Seconds: largest reference interval to interpolate across.
    offset : float
        Seconds added to the estimate's stamps before matching (clock offset).
    """

    method: str = "interpolate"
    max_dt: float = 0.02
    max_gap: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Association:
    """Estimate and reference poses paired one to one.

    Attributes
    ----------
    est, ref : Trajectory
        The same number ``M`` of poses; ``est.stamps[k]`` and ``ref.stamps[k]``
        are the paired times (equal under interpolation).
    est_index : (M,) int
        Indices of the paired poses in the original estimate.
    ref_index : (M,) int or None
        Indices in the original reference (``None`` under interpolation).
    method : str
    max_dt : float
        Seconds, the nearest-neighbour tolerance (``"nearest"``).
    max_gap : float
        Seconds, the widest reference interval used (``"interpolate"``).
    offset : float
        Seconds added to the estimate's stamps before matching.
    """

    est: Trajectory
    ref: Trajectory
    est_index: np.ndarray
    ref_index: np.ndarray | None
    method: str
    max_dt: float
    max_gap: float
    offset: float

    def __len__(self) -> int:
        return len(self.est)

    def settings(self) -> dict:
        """The association parameters, for result records."""
        return {"method": self.method, "max_dt": self.max_dt, "max_gap": self.max_gap, "offset": self.offset}


def _label(traj: Trajectory, default: str) -> str:
    return traj.name or default


def nearest_indices(
    stamps_a: np.ndarray, stamps_b: np.ndarray, max_dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """For every stamp of ``a`` the nearest stamp of ``b`` within ``max_dt``.

    Parameters
    ----------
    stamps_a, stamps_b : (N,), (K,) float, seconds, sorted
    max_dt : float, seconds

    Returns
    -------
    ia, ib : (M,) int
        Matched indices; ties pick the earlier stamp of ``b``.

    Examples
    --------
    >>> ia, ib = nearest_indices(np.array([0.0, 1.0, 5.0]), np.array([0.01, 0.9, 1.04]), 0.05)
    >>> ia.tolist(), ib.tolist()
    ([0, 1], [0, 2])
    """
    a = np.asarray(stamps_a, dtype=float)
    b = np.asarray(stamps_b, dtype=float)
    if len(a) == 0 or len(b) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    j = np.clip(np.searchsorted(b, a, side="right"), 0, len(b) - 1)
    d_ub = b[j] - a
    d_lb = np.where(j > 0, a - b[np.maximum(j - 1, 0)], np.inf)
    take_ub = (d_ub >= 0) & (d_ub <= max_dt) & (d_ub < d_lb)
    # an upper neighbour left of a (j clipped to the end): treat |d| as the distance
    d_last = np.abs(d_ub)
    take_ub |= (d_ub < 0) & (d_last <= max_dt)
    take_lb = ~take_ub & (d_lb <= max_dt)
    ok = take_ub | take_lb
    ib = np.where(take_ub, j, j - 1)
    return np.nonzero(ok)[0], ib[ok].astype(int)


def associate(
    est: Trajectory,
    ref: Trajectory,
    config: AssociationConfig | None = None,
    *,
    min_pairs: int = 3,
) -> Association:
    """Pair the poses of ``est`` with those of ``ref`` in time.

    Parameters
    ----------
    est, ref : Trajectory
        Estimate and reference; both are validated (finite, strictly increasing
        stamps, at least three poses).
    config : AssociationConfig, optional
        Method, tolerances and clock offset (default :class:`AssociationConfig`).
    min_pairs : int
        Fewer pairs raise :class:`TrajectoryError`.

    Returns
    -------
    Association

    Raises
    ------
    TrajectoryError
        Bad input trajectories, spans that do not overlap in time, or fewer
        than ``min_pairs`` pairs.
    """
    cfg = config or AssociationConfig()
    method, max_dt, max_gap, offset = cfg.method, cfg.max_dt, cfg.max_gap, cfg.offset
    if method not in METHODS:
        raise TrajectoryError(f"unknown association method {method!r}; use one of {METHODS}")
    en, rn = _label(est, "estimate"), _label(ref, "reference")
    est.validate(source=f"estimate {en!r}")
    ref.validate(source=f"reference {rn!r}")
    t_est = est.stamps + offset
    lo, hi = max(t_est[0], ref.stamps[0]), min(t_est[-1], ref.stamps[-1])
    slack = max_dt if method == "nearest" else 0.0
    if lo > hi + slack:
        raise TrajectoryError(
            f"estimate {en!r} ({t_est[0]:.3f}..{t_est[-1]:.3f} s) and reference {rn!r} "
            f"({ref.stamps[0]:.3f}..{ref.stamps[-1]:.3f} s) do not overlap in time"
        )
    if method == "nearest":
        if len(est) <= len(ref):
            ie, ir = nearest_indices(t_est, ref.stamps, max_dt)
        else:
            ir, ie = nearest_indices(ref.stamps, t_est, max_dt)
        ref_idx: np.ndarray | None = ir
        est_m, ref_m = est.subset(ie), ref.subset(ir)
    else:
        inside = (t_est >= ref.stamps[0]) & (t_est <= ref.stamps[-1])
        j = np.clip(np.searchsorted(ref.stamps, t_est, side="right"), 1, len(ref) - 1)
        gap = ref.stamps[j] - ref.stamps[j - 1]
        exact = np.isin(t_est, ref.stamps)
        ie = np.nonzero(inside & ((gap <= max_gap) | exact))[0]
        ref_idx = None
        est_m = est.subset(ie)
        ref_m = ref.interpolate(t_est[ie]) if len(ie) else ref.subset(ie)
    if len(ie) < min_pairs:
        what = f"within {max_dt} s" if method == "nearest" else f"inside its span (gaps <= {max_gap} s)"
        raise TrajectoryError(
            f"only {len(ie)} poses of estimate {en!r} pair with reference {rn!r} {what}; "
            f"at least {min_pairs} needed"
        )
    return Association(est_m, ref_m, ie, ref_idx, method, float(max_dt), float(max_gap), float(offset))
