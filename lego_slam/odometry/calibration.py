"""Calibrating wheel odometry: wheel radii and track width from a reference trajectory.

Systematic odometry errors come from a few numbers that are never quite
what the data sheet says: the two wheel radii (tyres squash under load,
differ by a fraction of a millimetre) and the track width (the contact
points are not where the ruler measured).  Given a reference trajectory —
ground truth in simulation, or later a scan-matching trajectory — over the
same time as the wheel readings, :func:`calibrate_wheels` finds ``r_L``, ``r_R``
and ``b`` by least squares:

1. the run is cut into windows (``window`` seconds); for each the reference
   gives the relative motion ``Δ = [Δx, Δy, Δθ]`` (in the frame of the
   window's first pose) and the encoders give the wheel rotations;
2. a linear start (Antonelli et al. 2005): ``Δθ = c_R Σdφ_R − c_L Σdφ_L``
   with ``c = r/b`` is linear in ``(c_L, c_R)``; with the headings that
   follow, ``Δx, Δy`` are linear in ``b``;
3. a nonlinear refinement of all three with exact arc integration in each
   window (``scipy.optimize.least_squares``), heading residuals weighted by
   ``heading_weight`` metres per radian.

The parameter standard deviations come from the Gauss-Newton covariance
``σ² (JᵀJ)⁻¹`` of the refinement.  UMBmark (Borenstein & Feng 1996) is in
:mod:`.umbmark`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import geometry as geo
from ..core.errors import CalibrationError
from ..core.trajectory import Trajectory
from .diffdrive import WheelReadings, body_increments, integrate, wheel_increments
from .params import DiffDriveParams


@dataclass(frozen=True)
class WheelCalibration:
    """Calibrated geometry and how well it explains the reference.

    Attributes
    ----------
    params : DiffDriveParams — the calibrated geometry
    nominal : DiffDriveParams — the starting point
    linear : DiffDriveParams — the closed-form linear estimate before refinement
    std : dict — one-sigma uncertainty of each geometric parameter, metres
    rms_nominal, rms_calibrated : dict — window residual RMS (``"xy_m"``, ``"theta_deg"``)
    n_windows : int
    settings : dict
    """

    params: DiffDriveParams
    nominal: DiffDriveParams
    linear: DiffDriveParams
    std: dict
    rms_nominal: dict
    rms_calibrated: dict
    n_windows: int
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "params": self.params.to_dict(),
            "nominal": self.nominal.to_dict(),
            "linear": self.linear.to_dict(),
            "std": dict(self.std),
            "rms_nominal": dict(self.rms_nominal),
            "rms_calibrated": dict(self.rms_calibrated),
            "n_windows": self.n_windows,
            "settings": dict(self.settings),
        }


def _windows(stamps: np.ndarray, window: float, min_steps: int) -> list[tuple[int, int]]:
    out, k0 = [], 0
    for k in range(1, len(stamps)):
        if stamps[k] - stamps[k0] >= window:
            if k - k0 >= min_steps:
                out.append((k0, k))
            k0 = k
    return out


def window_data(
    stamps: np.ndarray,
    wheel_angles: np.ndarray,
    reference: Trajectory,
    *,
    window: float = 2.0,
    min_steps: int = 3,
) -> tuple[list[np.ndarray], np.ndarray]:
    """Per-window wheel increments and reference motions.

    Parameters
    ----------
    stamps : (N,) float, seconds
    wheel_angles : (N, 2) float, radians ``[left, right]``
    reference : Trajectory
        Interpolated at the wheel stamps inside its span.

    Returns
    -------
    dphi : list of (K_w, 2) arrays, radians
    delta : (W, 3) reference motion ``[Δx, Δy, Δθ]`` per window, in the frame of its first pose
    """
    stamps = np.asarray(stamps, dtype=float)
    inside = (stamps >= reference.stamps[0]) & (stamps <= reference.stamps[-1])
    if inside.sum() < 2:
        raise CalibrationError(
            f"wheel readings ({stamps[0]:.3f}..{stamps[-1]:.3f} s) and reference {reference.name!r} "
            f"({reference.stamps[0]:.3f}..{reference.stamps[-1]:.3f} s) do not overlap in time"
        )
    t, ang = stamps[inside], np.asarray(wheel_angles, dtype=float)[inside]
    ref = reference.interpolate(t).se2
    ref[:, 2] = np.unwrap(ref[:, 2])
    dphi_all = np.diff(ang, axis=0)
    dphi, delta = [], []
    for k0, k1 in _windows(t, window, min_steps):
        dphi.append(dphi_all[k0:k1])
        rel = geo.relative(ref[k0], ref[k1])
        rel[2] = ref[k1, 2] - ref[k0, 2]  # unwrapped: a window may turn more than pi
        delta.append(rel)
    if len(delta) < 3:
        raise CalibrationError(f"only {len(delta)} calibration windows of {window} s; need at least 3")
    return dphi, np.array(delta)


def predict_windows(dphi: list[np.ndarray], params: DiffDriveParams) -> np.ndarray:
    """``(W, 3)`` motions predicted by exact-arc odometry with ``params`` for each window."""
    out = np.empty((len(dphi), 3))
    for i, d in enumerate(dphi):
        ds, dth = body_increments(d, params)
        out[i] = integrate(ds, dth)[-1]
    return out


def _rms(pred: np.ndarray, delta: np.ndarray) -> dict:
    e = pred - delta
    return {
        "xy_m": float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, 1)))),
        "theta_deg": float(np.degrees(np.sqrt(np.mean(e[:, 2] ** 2)))),
    }


def linear_calibration(
    dphi: list[np.ndarray], delta: np.ndarray, nominal: DiffDriveParams
) -> DiffDriveParams:
    """Closed-form two-stage estimate (heading → ``r/b`` ratios, then translation → ``b``)."""
    S = np.array([d.sum(0) for d in dphi])  # (W, 2) summed left/right rotation
    A = np.column_stack([-S[:, 0], S[:, 1]])
    (cl, cr), *_ = np.linalg.lstsq(A, delta[:, 2], rcond=None)
    a_list, y_list = [], []
    for d, dl in zip(dphi, delta):
        dth = cr * d[:, 1] - cl * d[:, 0]
        th = np.concatenate([[0.0], np.cumsum(dth)])
        tm = th[:-1] + 0.5 * dth
        u = 0.5 * (cr * d[:, 1] + cl * d[:, 0])  # ds / b
        a_list.append([np.sum(u * np.cos(tm)), np.sum(u * np.sin(tm))])
        y_list.append(dl[:2])
    a = np.ravel(a_list)
    y = np.ravel(y_list)
    b = float(a @ y / (a @ a))
    if not (cl > 0 and cr > 0 and b > 0):
        raise CalibrationError(
            f"linear calibration gave non-physical values (r_L/b={cl:.4g}, r_R/b={cr:.4g}, b={b:.4g}); "
            "the run needs both turning and straight driving"
        )
    return DiffDriveParams(cl * b, cr * b, b, nominal.ticks_per_rev)


def calibrate_wheels(
    wheels: WheelReadings,
    reference: Trajectory,
    nominal: DiffDriveParams | None = None,
    *,
    window: float = 2.0,
    heading_weight: float = 0.5,
) -> WheelCalibration:
    """Least-squares wheel radii and track width from wheel readings and a reference trajectory.

    Parameters
    ----------
    wheels : WheelReadings
        Stamps (seconds) and cumulative ``[left, right]`` wheel positions (radians or ticks).
    reference : Trajectory
        Poses of ``base_link`` (any fixed frame) covering the run.
    nominal : DiffDriveParams
        Starting geometry (and the ticks per revolution).
    window : float
        Seconds per calibration window.
    heading_weight : float
        Metres per radian: how heading residuals weigh against position residuals.

    Raises
    ------
    CalibrationError
        No overlap in time, too few windows, or a run without both turns and straight motion.
    """
    from scipy.optimize import least_squares  # scipy: slow to import

    nominal = nominal or DiffDriveParams()
    ang = np.asarray(wheels.positions, dtype=float)
    if wheels.units == "ticks":
        ang = np.concatenate([[np.zeros(2)], np.cumsum(wheel_increments(ang, nominal, units="ticks"), 0)])
    dphi, delta = window_data(wheels.stamps, ang, reference, window=window)
    if np.ptp(delta[:, 2]) < 1e-3 or np.abs(delta[:, 0]).max() < 1e-3:
        raise CalibrationError("reference run has no turning or no translation: geometry unobservable")
    lin = linear_calibration(dphi, delta, nominal)
    w = np.array([1.0, 1.0, heading_weight])

    def resid(p):
        return ((predict_windows(dphi, DiffDriveParams(*p, nominal.ticks_per_rev)) - delta) * w).ravel()

    x0 = np.array([lin.wheel_radius_left, lin.wheel_radius_right, lin.track_width])
    sol = least_squares(resid, x0, x_scale=x0, method="lm")
    params = DiffDriveParams(*sol.x, nominal.ticks_per_rev)
    dof = max(sol.fun.size - 3, 1)
    sigma2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * sigma2
        std = dict(zip(("wheel_radius_left", "wheel_radius_right", "track_width"), np.sqrt(np.diag(cov))))
    except np.linalg.LinAlgError:
        std = {k: float("nan") for k in ("wheel_radius_left", "wheel_radius_right", "track_width")}
    return WheelCalibration(
        params,
        nominal,
        lin,
        {k: float(v) for k, v in std.items()},
        _rms(predict_windows(dphi, nominal), delta),
        _rms(predict_windows(dphi, params), delta),
        len(delta),
        {"window_s": window, "heading_weight": heading_weight, "reference": reference.name},
    )
