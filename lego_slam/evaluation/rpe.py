"""Relative pose error (RPE) over a distance, a time or a number of frames.

For index pairs ``(i, j)`` of the associated poses the relative-motion error
is ``E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)`` (Sturm et al. 2012, evo): its
translation ``|t(E)|`` in metres and its rotation angle in degrees.  Pairs
are chosen by a delta in ``"m"`` (travelled distance), ``"s"`` (time) or
``"frames"``; with ``all_pairs=False`` the trajectory is cut into
consecutive segments of ``delta``, with ``all_pairs=True`` every pose starts
a pair whose separation is within ``rel_tol·delta`` of the target (evo's
semantics, except that the delta is measured on the *reference* by default,
``pairs_from="reference"``; evo measures the estimate unless
``pairs_from_reference=True``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..core import geometry as geo
from ..core.errors import TrajectoryError
from ..core.trajectory import Trajectory
from .association import AssociationConfig, associate
from .stats import ErrorStats, rotation_angle_deg

DELTA_UNITS = ("m", "s", "frames")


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


def pair_span(traj: Trajectory, unit: str = "m") -> float:
    """How far ``traj`` reaches in RPE ``unit``: path length (m), duration (s) or poses after the first (frames).

    A delta beyond this yields no pair (:func:`pair_indices`).

    Examples
    --------
    >>> t = Trajectory.from_se2(np.arange(5.0), np.c_[0.1 * np.arange(5.0), np.zeros((5, 2))])
    >>> round(pair_span(t, "m"), 3), pair_span(t, "s"), pair_span(t, "frames")
    (0.4, 4.0, 4.0)
    """
    if unit not in DELTA_UNITS:
        raise TrajectoryError(f"unknown RPE delta unit {unit!r}; use one of {DELTA_UNITS}")
    if unit == "m":
        return float(traj.path_length)
    if unit == "s":
        return float(traj.duration)
    return float(max(len(traj) - 1, 0))


def rpe(
    est: Trajectory,
    ref: Trajectory,
    *,
    delta: float = 1.0,
    unit: str = "m",
    all_pairs: bool = False,
    rel_tol: float = 0.1,
    pairs_from: str = "reference",
    association: AssociationConfig | None = None,
) -> RPEResult:
    """Relative pose error of ``est`` against ``ref`` over ``delta`` ``unit``.

    Parameters
    ----------
    delta, unit, all_pairs, rel_tol
        Pair selection, see :func:`pair_indices`.
    pairs_from : {"reference", "estimate"}
        Which of the associated trajectories the delta is measured on.
    association : AssociationConfig, optional
        Time association (method, tolerances, clock offset), see
        :func:`~lego_slam.evaluation.association.associate`.

    Raises
    ------
    TrajectoryError
        Bad input, no overlap, or no pair at this delta (trajectory shorter than ``delta``).
    """
    if pairs_from not in ("reference", "estimate"):
        raise TrajectoryError(f"pairs_from must be 'reference' or 'estimate', got {pairs_from!r}")
    a = associate(est, ref, association)
    base = a.ref if pairs_from == "reference" else a.est
    pairs = pair_indices(base, delta, unit, all_pairs=all_pairs, rel_tol=rel_tol)
    if len(pairs) == 0:
        span = pair_span(base, unit)
        raise TrajectoryError(
            f"RPE of {est.name or 'estimate'!r}: delta {delta:g} {unit} yields no pose pair "
            f"(the {pairs_from} spans {span:.3f} {unit}); use a smaller delta, below {span:.3g} {unit}, "
            "or the unit 'frames'"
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
