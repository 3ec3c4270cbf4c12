"""Evaluation: how good is a trajectory?

The yardstick every other part of the kit is measured with:

* time association of an estimate with a reference (:mod:`.association`),
* Umeyama alignment in SE(2), SE(3) or Sim(3) (:mod:`.alignment`),
* absolute trajectory error and final drift (:mod:`.metrics`), relative pose
  error over a distance, a time or a number of frames (:mod:`.rpe`),
* the relations metric of Kümmerle et al. 2009 (:mod:`.relations`),
* side-by-side comparison tables (:mod:`.compare`).

TUM files and :class:`~lego_slam.core.trajectory.Trajectory` come from
:mod:`lego_slam.core.trajectory` and are re-exported here for convenience.
"""

from __future__ import annotations

from ..core.trajectory import Trajectory, read_tum, write_tum
from .alignment import KINDS as ALIGNMENTS
from .alignment import Alignment, fit_alignment, umeyama
from .association import Association, AssociationConfig, associate, nearest_indices
from .compare import Comparison, compare
from .metrics import (
    ATEResult,
    DriftResult,
    ErrorStats,
    RPEResult,
    ate,
    drift,
    pair_indices,
    relative_errors,
    rotation_angle_deg,
    rpe,
)
from .relations import Relations, RelationsResult, read_relations, relations_error

__all__ = [
    "ALIGNMENTS",
    "ATEResult",
    "Alignment",
    "Association",
    "AssociationConfig",
    "Comparison",
    "DriftResult",
    "ErrorStats",
    "RPEResult",
    "Relations",
    "RelationsResult",
    "Trajectory",
    "associate",
    "ate",
    "compare",
    "drift",
    "fit_alignment",
    "nearest_indices",
    "pair_indices",
    "read_relations",
    "read_tum",
    "relations_error",
    "relative_errors",
    "rotation_angle_deg",
    "rpe",
    "umeyama",
    "write_tum",
]
