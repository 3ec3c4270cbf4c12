"""Trajectory error metrics: ATE, RPE (over distance, time or frames) and final drift.

All metrics take an estimate and a reference :class:`~lego_slam.trajectory.Trajectory`,
associate them in time (:func:`~lego_slam.evaluation.association.associate`),
and return a result dataclass holding the numbers *and* the settings that
produced them (``to_dict()`` for JSON).

Definitions (as in Sturm et al. 2012 and evo):

* **ATE** — after aligning the estimate (``align``), the error of pose ``i``
  is ``|p_ref,i − p_est,i|`` (metres) and the rotation angle of
  ``R_ref,iᵀ R_est,i`` (degrees).
* **RPE** — for index pairs ``(i, j)``, the relative-motion error
  ``E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)``; translation part ``|t(E)|`` (metres)
  and rotation angle of ``E`` (degrees).  Pairs are chosen by a delta in
  ``"m"`` (travelled distance), ``"s"`` (time) or ``"frames"``; with
  ``all_pairs=False`` the trajectory is cut into consecutive segments of
  ``delta``, with ``all_pairs=True`` every pose starts a pair whose delta is
  within ``rel_tol·delta`` of the target (evo's semantics, except that the
  path is measured on the *reference* by default, ``pairs_from="reference"``;
  evo measures the estimate unless ``pairs_from_reference=True``).
* **drift** — after aligning the first poses, the final position error as a
  percentage of the reference's path length, and the final heading error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .. import geometry as geo
from ..errors import TrajectoryError
from ..trajectory import Trajectory
from .alignment import Alignment, fit_alignment
from .association import associate

DELTA_UNITS = ("m", "s", "frames")


@dataclass(frozen=True)
class ErrorStats:
    """Summary of a vector of errors (one unit)."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    n: int

    @classmethod
    def of(cls, e: np.ndarray) -> ErrorStats:
        e = np.asarray(e, dtype=float)
        if e.size == 0:
            nan = float("nan")
            return cls(nan, nan, nan, nan, nan, nan, 0)
        return cls(
            float(np.sqrt(np.mean(e**2))),
            float(e.mean()),
            float(np.median(e)),
            float(e.std()),
            float(e.min()),
            float(e.max()),
            int(e.size),
        )


def _assoc_kwargs(method: str, max_dt: float, max_gap: float, offset: float) -> dict:
    return {"method": method, "max_dt": max_dt, "max_gap": max_gap, "offset": offset}


@dataclass(frozen=True)
class ATEResult:
    """Absolute trajectory error.

    Attributes
    ----------
    translation : ErrorStats, metres
    rotation : ErrorStats, degrees
    alignment : Alignment
    settings : dict
        Association and alignment parameters.
    stamps : (M,) float, seconds — paired times (estimate clock)
    errors : (M,) float, metres — per-pose position error
    rot_errors : (M,) float, degrees
    """

    name: str
    translation: ErrorStats
    rotation: ErrorStats
    alignment: Alignment
    settings: dict
    stamps: np.ndarray = field(repr=False)
    errors: np.ndarray = field(repr=False)
    rot_errors: np.ndarray = field(repr=False)

    @property
    def rmse(self) -> float:
        return self.translation.rmse

    def to_dict(self, *, per_pose: bool = False) -> dict:
        d = {
            "metric": "ate",
            "name": self.name,
            "translation_m": asdict(self.translation),
            "rotation_deg": asdict(self.rotation),
            "alignment": self.alignment.to_dict(),
            "settings": dict(self.settings),
        }
        if per_pose:
            d["stamps"] = self.stamps.tolist()
            d["errors_m"] = self.errors.tolist()
            d["rot_errors_deg"] = self.rot_errors.tolist()
        return d


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Rotation angles (degrees, ``[0, 180]``) of matrices ``(..., 3, 3)``, accurate near 0.

    ``atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2)`` keeps full precision for small
    angles, where ``arccos`` of the trace loses half the digits.
    """
    R = np.asarray(R, dtype=float)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = 0.5 * np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.degrees(np.arctan2(s, c))


def ate(
    est: Trajectory,
    ref: Trajectory,
    *,
    align: str = "se3",
    align_n: int | None = None,
    method: str = "interpolate",
    max_dt: float = 0.02,
    max_gap: float = 1.0,
    offset: float = 0.0,
) -> ATEResult:
    """Absolute trajectory error of ``est`` against ``ref``.

    Parameters
    ----------
    est, ref : Trajectory
    align : {"se3", "sim3", "se2", "first", "none"}
        Transform removed before measuring (see :mod:`.alignment`).
    align_n : int, optional
        Fit the alignment on the first ``align_n`` pairs only.
    method, max_dt, max_gap, offset
        Time association, see :func:`~lego_slam.evaluation.association.associate`.

    Raises
    ------
    TrajectoryError
        Bad trajectories, no overlap in time, too few pairs, degenerate alignment.
    """
    a = associate(est, ref, **_assoc_kwargs(method, max_dt, max_gap, offset))
    al = fit_alignment(a.est, a.ref, align, n=align_n)
    e = al.apply(a.est)
    err = np.linalg.norm(a.ref.positions - e.positions, axis=1)
    Rr = geo.quat_to_matrix(a.ref.quaternions)
    Re = geo.quat_to_matrix(e.quaternions)
    rot = rotation_angle_deg(np.swapaxes(Rr, 1, 2) @ Re)
    settings = {**a.settings(), "align": align, "align_n": align_n, "n_pairs": len(a)}
    return ATEResult(
        est.name, ErrorStats.of(err), ErrorStats.of(rot), al, settings, a.est.stamps.copy(), err, rot
    )


def pair_indices(
    traj: Trajectory, delta: float, unit: str = "m", *, all_pairs: bool = False, rel_tol: float = 0.1
) -> np.ndarray:
    """Index pairs ``(i, j)`` whose separation along ``traj`` is ``delta``.

    Parameters
    ----------
    traj : Trajectory
        Trajectory measured (positions for ``"m"``, stamps for ``"s"``).
    delta : float
        Metres (``"m"``), seconds (``"s"``) or a whole number of poses (``"frames"``).
    all_pairs : bool
        Every pose starts a pair (the separation nearest to ``delta``, kept
        when within ``rel_tol * delta``), instead of consecutive segments.

    Returns
    -------
    (P, 2) int

    Examples
    --------
    >>> t = Trajectory.from_se2(np.arange(5.0), np.c_[np.arange(5.0), np.zeros((5, 2))])
    >>> pair_indices(t, 2, "frames").tolist()
    [[0, 2], [2, 4]]
    >>> pair_indices(t, 2.0, "m", all_pairs=True).tolist()
    [[0, 2], [1, 3], [2, 4]]
    """
    if unit not in DELTA_UNITS:
        raise TrajectoryError(f"unknown RPE delta unit {unit!r}; use one of {DELTA_UNITS}")
    if not delta > 0:
        raise TrajectoryError(f"RPE delta must be positive, got {delta}")
    n = len(traj)
    if unit == "frames":
        if float(delta) != int(delta):
            raise TrajectoryError(f"RPE delta in frames must be a whole number, got {delta}")
        k = int(delta)
        if all_pairs:
            i = np.arange(max(n - k, 0))
            return np.column_stack([i, i + k]).astype(int).reshape(-1, 2)
        ids = np.arange(0, n, k)
        return np.column_stack([ids[:-1], ids[1:]]).astype(int).reshape(-1, 2)
    if unit == "m":
        steps = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1)
    else:
        steps = np.diff(traj.stamps)
    if all_pairs:
        # acc is non-decreasing: the separation nearest to delta from pose i sits at the first
        # index reaching acc[i] + delta or just before it (the first of a run of equal values,
        # as evo's argmin picks)
        acc = np.concatenate([[0.0], np.cumsum(steps)])
        i = np.arange(n - 1)
        target = acc[i] + delta
        hi = np.clip(np.searchsorted(acc, target, side="left"), i + 1, n - 1)
        lo = np.maximum(hi - 1, i + 1)
        lo = np.maximum(np.searchsorted(acc, acc[lo], side="left"), i + 1)
        d_hi = np.abs(acc[hi] - target)
        d_lo = np.abs(acc[lo] - target)
        j = np.where(d_lo <= d_hi, lo, hi)
        keep = np.abs(acc[j] - target) <= rel_tol * delta
        return np.column_stack([i[keep], j[keep]]).astype(int).reshape(-1, 2)
    ids = [0]
    run = 0.0
    for i, s in enumerate(steps, start=1):
        run += float(s)
        if run >= delta:
            ids.append(i)
            run = 0.0
    ids_a = np.array(ids, dtype=int)
    return np.column_stack([ids_a[:-1], ids_a[1:]]).reshape(-1, 2)


@dataclass(frozen=True)
class RPEResult:
    """Relative pose error over a fixed delta.

    Attributes
    ----------
    translation : ErrorStats, metres (per pair, not per metre)
    rotation : ErrorStats, degrees
    delta, unit : float, str
    pairs : (P, 2) int — indices into the associated poses
    """

    name: str
    translation: ErrorStats
    rotation: ErrorStats
    delta: float
    unit: str
    settings: dict
    pairs: np.ndarray = field(repr=False)
    errors: np.ndarray = field(repr=False)
    rot_errors: np.ndarray = field(repr=False)

    def to_dict(self, *, per_pair: bool = False) -> dict:
        d = {
            "metric": "rpe",
            "name": self.name,
            "delta": self.delta,
            "unit": self.unit,
            "translation_m": asdict(self.translation),
            "rotation_deg": asdict(self.rotation),
            "settings": dict(self.settings),
        }
        if per_pair:
            d["pairs"] = self.pairs.tolist()
            d["errors_m"] = self.errors.tolist()
            d["rot_errors_deg"] = self.rot_errors.tolist()
        return d


def relative_errors(est_T: np.ndarray, ref_T: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) of ``(Q_i⁻¹Q_j)⁻¹(P_i⁻¹P_j)`` for each pair.

    ``est_T``, ``ref_T`` are ``(N, 4, 4)`` poses ``P`` and ``Q``; ``pairs`` ``(K, 2)``.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    P_rel = geo.invert_transform(est_T[i]) @ est_T[j]
    Q_rel = geo.invert_transform(ref_T[i]) @ ref_T[j]
    E = geo.invert_transform(Q_rel) @ P_rel
    return np.linalg.norm(E[:, :3, 3], axis=1), rotation_angle_deg(E[:, :3, :3]).reshape(-1)


def rpe(
    est: Trajectory,
    ref: Trajectory,
    *,
    delta: float = 1.0,
    unit: str = "m",
    all_pairs: bool = False,
    rel_tol: float = 0.1,
    pairs_from: str = "reference",
    method: str = "interpolate",
    max_dt: float = 0.02,
    max_gap: float = 1.0,
    offset: float = 0.0,
) -> RPEResult:
    """Relative pose error of ``est`` against ``ref`` over ``delta`` ``unit``.

    Parameters
    ----------
    delta, unit, all_pairs, rel_tol
        Pair selection, see :func:`pair_indices`.
    pairs_from : {"reference", "estimate"}
        Which of the associated trajectories the delta is measured on.
    method, max_dt, max_gap, offset
        Time association.

    Raises
    ------
    TrajectoryError
        Bad input, no overlap, or no pair at this delta (trajectory shorter than ``delta``).
    """
    if pairs_from not in ("reference", "estimate"):
        raise TrajectoryError(f"pairs_from must be 'reference' or 'estimate', got {pairs_from!r}")
    a = associate(est, ref, **_assoc_kwargs(method, max_dt, max_gap, offset))
    base = a.ref if pairs_from == "reference" else a.est
    pairs = pair_indices(base, delta, unit, all_pairs=all_pairs, rel_tol=rel_tol)
    if len(pairs) == 0:
        span = base.path_length if unit == "m" else base.duration if unit == "s" else len(base)
        raise TrajectoryError(
            f"RPE of {est.name or 'estimate'!r}: delta {delta} {unit} yields no pose pair "
            f"(the {pairs_from} spans {span:.3f} {unit})"
        )
    te, re_ = relative_errors(a.est.matrices, a.ref.matrices, pairs)
    settings = {
        **a.settings(),
        "all_pairs": all_pairs,
        "rel_tol": rel_tol,
        "pairs_from": pairs_from,
        "n_pairs": len(pairs),
    }
    return RPEResult(
        est.name, ErrorStats.of(te), ErrorStats.of(re_), float(delta), unit, settings, pairs, te, re_
    )


@dataclass(frozen=True)
class DriftResult:
    """Error at the end of a run after aligning the first poses.

    Attributes
    ----------
    final_error : float, metres
    path_length : float, metres — of the (associated) reference
    drift_percent : float — ``100 * final_error / path_length``
    final_heading_error_deg : float — signed, wrapped, estimate minus reference
    """

    name: str
    final_error: float
    path_length: float
    drift_percent: float
    final_heading_error_deg: float
    settings: dict

    def to_dict(self) -> dict:
        d = asdict(self)
        d["metric"] = "drift"
        return d


def drift(
    est: Trajectory,
    ref: Trajectory,
    *,
    method: str = "interpolate",
    max_dt: float = 0.02,
    max_gap: float = 1.0,
    offset: float = 0.0,
) -> DriftResult:
    """Final drift of ``est`` after moving its first pose onto the reference's first pose.

    Raises
    ------
    TrajectoryError
        Bad input, no overlap, or a reference that does not move.
    """
    a = associate(est, ref, **_assoc_kwargs(method, max_dt, max_gap, offset))
    e = fit_alignment(a.est, a.ref, "first").apply(a.est)
    length = a.ref.path_length
    if length <= 0:
        raise TrajectoryError(f"reference {ref.name or 'reference'!r} does not move: drift undefined")
    final = float(np.linalg.norm(e.positions[-1] - a.ref.positions[-1]))
    dyaw = float(geo.wrap_angle(e.se2[-1, 2] - a.ref.se2[-1, 2]))
    settings = {**a.settings(), "align": "first", "n_pairs": len(a)}
    return DriftResult(
        est.name, final, float(length), 100.0 * final / length, float(np.degrees(dyaw)), settings
    )


__all__ = [
    "ATEResult",
    "Alignment",
    "DriftResult",
    "ErrorStats",
    "RPEResult",
    "ate",
    "drift",
    "pair_indices",
    "relative_errors",
    "rotation_angle_deg",
    "rpe",
]
