"""Summary statistics of error vectors and an accurate rotation angle, shared by the metrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Rotation angles (degrees, ``[0, 180]``) of matrices ``(..., 3, 3)``, accurate near 0.

    ``atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2)`` keeps full precision for small
    angles, where ``arccos`` of the trace (:func:`lego_slam.core.geometry.rotation_angle`,
    used by the camera and marker stages) loses half the digits.
    """
    R = np.asarray(R, dtype=float)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = 0.5 * np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.degrees(np.arctan2(s, c))
