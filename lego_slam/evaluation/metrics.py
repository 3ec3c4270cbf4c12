"""Trajectory error metrics: ATE and final drift (RPE lives in :mod:`.rpe`, re-exported here).

All metrics take an estimate and a reference :class:`~lego_slam.core.trajectory.Trajectory`,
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

from ..core import geometry as geo
from ..core.errors import TrajectoryError
from ..core.trajectory import Trajectory
from .alignment import Alignment, fit_alignment
from .association import AssociationConfig, associate
from .rpe import DELTA_UNITS, RPEResult, pair_indices, relative_errors, rpe
from .stats import ErrorStats, rotation_angle_deg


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


def ate(
    est: Trajectory,
    ref: Trajectory,
    *,
    align: str = "se3",
    align_n: int | None = None,
    association: AssociationConfig | None = None,
) -> ATEResult:
    """Absolute trajectory error of ``est`` against ``ref``.

    Parameters
    ----------
    est, ref : Trajectory
    align : {"se3", "sim3", "se2", "first", "none"}
        Transform removed before measuring (see :mod:`.alignment`).
    align_n : int, optional
        Fit the alignment on the first ``align_n`` pairs only.
    association : AssociationConfig, optional
        Time association (method, tolerances, clock offset), see
        :func:`~lego_slam.evaluation.association.associate`.

    Raises
    ------
    TrajectoryError
        Bad trajectories, no overlap in time, too few pairs, degenerate alignment.
    """
    a = associate(est, ref, association)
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
    association: AssociationConfig | None = None,
) -> DriftResult:
    """Final drift of ``est`` after moving its first pose onto the reference's first pose.

    ``association`` is the time association, as in :func:`ate`.

    Raises
    ------
    TrajectoryError
        Bad input, no overlap, or a reference that does not move.
    """
    a = associate(est, ref, association)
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
    "DELTA_UNITS",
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
