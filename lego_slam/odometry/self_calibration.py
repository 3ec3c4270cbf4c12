"""Wheel self-calibration: the wheels' scale and track width from scan matching, online.

A wheel radius a little off scales every wheel translation by the same
factor, and a track width off scales every wheel rotation; scan matching in a
well-constrained scene measures both.  Over *segments* (the motion between
two moments, e.g. consecutive keyframes) the estimator compares the lidar
odometry's increment with the wheels':

* translation scale ``s`` — least squares ``|t_lidar| ≈ s · |t_wheel|`` over
  segments with enough translation;
* rotation scale ``s_θ`` — least squares ``θ_lidar ≈ s_θ · θ_wheel`` over
  segments with enough rotation.

Both fits keep only segments whose ratio lies within ``tolerance`` of the
median ratio, so a bad registration does not pull them.  With wheel radii
``r = s · r_nominal`` the track width is ``b = (s / s_θ) · b_nominal``
(:attr:`WheelScale.track_width_factor`), and :meth:`WheelScale.correct` turns
a nominal wheel increment into a calibrated one.

Examples
--------
>>> import numpy as np
>>> est = WheelScaleEstimator()
>>> for k in range(8):
...     wheel = np.array([0.3, 0.0, 0.2 * (k % 2)])
...     est.add(wheel, wheel * [1.01, 1.01, 0.97])
>>> ws = est.estimate()
>>> round(ws.scale, 6), round(ws.rotation_scale, 6), ws.n_translation, ws.n_rotation
(1.01, 0.97, 8, 4)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["WheelScale", "WheelScaleEstimator", "fit_scale"]


@dataclass(frozen=True)
class WheelScale:
    """Calibrated wheel factors (NaN where not enough motion was seen).

    Attributes
    ----------
    scale : float
        True over nominal wheel radius: lidar over wheel translation.
    rotation_scale : float
        Lidar over wheel rotation.
    n_translation, n_rotation : int
        Segments the two fits kept.
    """

    scale: float = math.nan
    rotation_scale: float = math.nan
    n_translation: int = 0
    n_rotation: int = 0

    @property
    def track_width_factor(self) -> float:
        """True over nominal track width, ``scale / rotation_scale``."""
        return self.scale / self.rotation_scale

    def correct(self, delta: ArrayLike) -> np.ndarray:
        """A nominal wheel increment ``[dx, dy, dθ]`` with the calibrated factors (NaN ones left out)."""
        d = np.array(delta, dtype=float).reshape(3)
        if math.isfinite(self.scale):
            d[:2] *= self.scale
        if math.isfinite(self.rotation_scale):
            d[2] *= self.rotation_scale
        return d

    def to_dict(self) -> dict:
        return {
            "scale": self.scale,
            "rotation_scale": self.rotation_scale,
            "track_width_factor": self.track_width_factor,
            "n_translation": self.n_translation,
            "n_rotation": self.n_rotation,
        }


def fit_scale(wheel: ArrayLike, lidar: ArrayLike, tolerance: float = 0.05) -> tuple[float, int]:
    """Robust least-squares factor ``s`` with ``lidar ≈ s · wheel``.

    Parameters
    ----------
    wheel, lidar : (N,) float
        Paired signed amounts (segment lengths or rotations); ``wheel`` non-zero.
    tolerance : float
        Pairs whose ratio differs from the median ratio by more than this
        share of it are left out.

    Returns
    -------
    scale : float
        NaN when no pair is given.
    n : int
        Pairs kept.
    """
    w = np.asarray(wheel, dtype=float).reshape(-1)
    li = np.asarray(lidar, dtype=float).reshape(-1)
    if len(w) == 0:
        return math.nan, 0
    ratio = li / w
    med = float(np.median(ratio))
    keep = np.abs(ratio - med) <= tolerance * abs(med)
    w, li = w[keep], li[keep]
    return float(w @ li / (w @ w)), int(keep.sum())


class WheelScaleEstimator:
    """Segment pairs (wheel increment, lidar increment) and the wheel factors they give.

    Parameters
    ----------
    min_translation : float
        Segments with less wheel translation (metres) do not enter the scale fit.
    min_rotation : float
        Segments with less wheel rotation (radians) do not enter the rotation fit.
    tolerance : float
        Outlier gate of :func:`fit_scale`.
    """

    def __init__(
        self, min_translation: float = 0.1, min_rotation: float = 0.1, tolerance: float = 0.05
    ) -> None:
        self.min_translation = min_translation
        self.min_rotation = min_rotation
        self.tolerance = tolerance
        self._t: list[tuple[float, float]] = []
        self._r: list[tuple[float, float]] = []
        self._cache: WheelScale | None = None

    def __len__(self) -> int:
        return len(self._t) + len(self._r)

    def add(self, wheel_delta: ArrayLike, lidar_delta: ArrayLike) -> None:
        """One segment: the wheels' and the lidar's ``[dx, dy, dθ]`` over the same stretch of time."""
        w = np.asarray(wheel_delta, dtype=float).reshape(3)
        li = np.asarray(lidar_delta, dtype=float).reshape(3)
        tw = math.hypot(w[0], w[1])
        if tw >= self.min_translation:
            self._t.append((tw, math.hypot(li[0], li[1])))
            self._cache = None
        if abs(w[2]) >= self.min_rotation:
            self._r.append((float(w[2]), float(li[2])))
            self._cache = None

    def estimate(self) -> WheelScale:
        """The current factors (refitted only after new segments)."""
        if self._cache is None:
            t = np.array(self._t).reshape(-1, 2)
            r = np.array(self._r).reshape(-1, 2)
            s, nt = fit_scale(t[:, 0], t[:, 1], self.tolerance)
            sr, nr = fit_scale(r[:, 0], r[:, 1], self.tolerance)
            self._cache = WheelScale(s, sr, nt, nr)
        return self._cache
