"""Robust kernels for pose-graph edges, applied by iteratively reweighted least squares.

Every kernel is a function ``ρ(s)`` of an edge's squared Mahalanobis error
``s = eᵀ Ω e`` (dimensionless, a χ² value) with ``ρ(s) = s`` for small ``s``.
The optimiser minimises ``Σ ρ(s_ij)``; at each iteration it solves the
ordinary least-squares problem with every information matrix scaled by the
weight ``w = ρ'(s)`` evaluated at the current poses.  All kernels here are
concave in ``s``, so each reweighted step that lowers the weighted χ² also
lowers the robust cost (a majorise–minimise scheme).

* ``huber`` (width ``δ`` in units of ``√s``): ``ρ = s`` for ``s ≤ δ²``, else
  ``2δ√s − δ²``; weight ``min(1, δ/√s)``.  Bounded influence, not redescending:
  a gross outlier still pulls.
* ``cauchy`` (width ``c`` in units of ``√s``): ``ρ = c² log(1 + s/c²)``;
  weight ``1 / (1 + s/c²)``.
* ``dcs`` — Dynamic Covariance Scaling (Agarwal, Tipaldi, Spinello, Stachniss,
  Burgard, ICRA 2013), the closed form of switchable constraints (Sünderhauf
  and Protzel 2012) with switch prior ``Φ`` (in units of ``s``): each edge's
  information is scaled by ``σ² `` with ``σ = min(1, 2Φ / (Φ + s))``.  That
  weight is ``ρ'`` of the bounded kernel ``ρ = s`` for ``s ≤ Φ`` and
  ``3Φ − 4Φ² / (Φ + s)`` beyond: a false loop closure costs at most ``3Φ``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["CHI2_3DOF_95", "DEFAULT_WIDTH", "KERNELS", "kernel_cost", "kernel_weight"]

FloatArray = NDArray[np.float64]
KERNELS = ("none", "huber", "cauchy", "dcs")
#: The 95 % point of χ² with 3 degrees of freedom: a correct SE(2) edge stays below it 19 times in 20.
CHI2_3DOF_95 = 7.814727903251178
#: Default widths: every kernel leaves a correct edge (``s`` up to :data:`CHI2_3DOF_95`) almost
#: untouched.  Agarwal et al. suggest DCS Φ = 1; on simulated Manhattan graphs that also
#: down-weights many correct loop closures and IRLS then needs many more iterations.
DEFAULT_WIDTH = {
    "none": 1.0,
    "huber": float(np.sqrt(CHI2_3DOF_95)),
    "cauchy": float(np.sqrt(CHI2_3DOF_95)),
    "dcs": CHI2_3DOF_95,
}


def _check(kernel: str, width: float) -> None:
    if kernel not in KERNELS:
        raise ValueError(f"unknown robust kernel {kernel!r}; choose one of {KERNELS}")
    if not width > 0:
        raise ValueError(f"kernel width must be positive, got {width}")


def kernel_cost(kernel: str, s: FloatArray, width: float) -> FloatArray:
    """Robust cost ``ρ(s)`` of squared errors ``s`` ``(E,)``.

    Examples
    --------
    >>> kernel_cost("huber", np.array([1.0, 16.0]), 2.0).tolist()
    [1.0, 12.0]
    """
    _check(kernel, width)
    s = np.asarray(s, dtype=float)
    if kernel == "none":
        return s.copy()
    if kernel == "huber":
        r = np.sqrt(s)
        return np.where(r <= width, s, 2.0 * width * r - width * width)
    if kernel == "cauchy":
        c2 = width * width
        return c2 * np.log1p(s / c2)
    phi = width
    return np.where(s <= phi, s, 3.0 * phi - 4.0 * phi * phi / (phi + s))


def kernel_weight(kernel: str, s: FloatArray, width: float) -> FloatArray:
    """IRLS weight ``ρ'(s)`` in ``(0, 1]`` of squared errors ``s`` ``(E,)``.

    Examples
    --------
    >>> kernel_weight("dcs", np.array([0.5, 3.0]), 1.0).tolist()
    [1.0, 0.25]
    """
    _check(kernel, width)
    s = np.asarray(s, dtype=float)
    if kernel == "none":
        return np.ones_like(s)
    if kernel == "huber":
        r = np.sqrt(s)
        return np.where(r <= width, 1.0, width / np.maximum(r, 1e-300))
    if kernel == "cauchy":
        return 1.0 / (1.0 + s / (width * width))
    phi = width
    scale = np.minimum(1.0, 2.0 * phi / (phi + s))
    return scale * scale
