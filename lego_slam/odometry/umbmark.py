"""UMBmark: the bidirectional square-path test of Borenstein & Feng (1996).

The robot drives a square of side ``L`` clockwise and counter-clockwise,
``n`` times each, steering by its own (uncalibrated) odometry, and the
return-position errors ``(ε_x, ε_y)`` are measured.  Two systematic errors
dominate and show up differently in the two directions:

* **Type A** — the track width is wrong (``E_b``): every nominal 90° turn is
  really ``90° − α``; the error adds up in opposite senses for cw and ccw;
* **Type B** — unequal wheel diameters (``E_d = D_R/D_L``): every straight leg
  curves by ``β``; the error adds up in the same sense.

To first order (start at the origin heading +x; cw runs turn right)::

    x_cw = −2L(α + β)    y_cw = −2L(α + β)
    x_ccw = 2L(β − α)    y_ccw = −2L(β − α)

so from the centres of gravity of the return errors
``α = (x_cw + x_ccw)/(−4L)`` and ``β = (x_cw − x_ccw)/(−4L)`` (and the same
from ``y``; both are averaged).  Then the legs' radius of curvature
``R = (L/2)/sin(β/2)``, ``E_d = (R + b/2)/(R − b/2)`` and
``E_b = 90°/(90° − α)``; the corrected geometry is ``b' = E_b·b`` and
``r_L' = r·2/(E_d + 1)``, ``r_R' = r·2/(1/E_d + 1)`` (mean radius kept).
The test's figure of merit is ``E_max,syst``: the larger distance of the two
centres of gravity from the start.

:func:`simulate_square` is a simulated robot for the test: it turns its
wheels as its nominal odometry commands and moves with its true geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import CalibrationError
from .diffdrive import body_increments, integrate
from .params import DiffDriveParams


def square_wheel_program(
    side: float, direction: str, nominal: DiffDriveParams, n_sub: int = 40
) -> np.ndarray:
    """Wheel rotation steps ``(K, 2)`` (rad) that drive a square by ``nominal`` odometry.

    Each leg rolls both wheels by ``side/r``; each corner turns in place by
    ±90° (right for ``"cw"``, left for ``"ccw"``) as the nominal track width computes it.
    """
    if direction not in ("cw", "ccw"):
        raise CalibrationError(f"UMBmark direction must be 'cw' or 'ccw', got {direction!r}")
    s = 1.0 if direction == "ccw" else -1.0
    leg = np.tile([side / nominal.wheel_radius_left, side / nominal.wheel_radius_right], (n_sub, 1)) / n_sub
    arc = (np.pi / 2) * nominal.track_width / 2
    turn = np.tile([-s * arc / nominal.wheel_radius_left, s * arc / nominal.wheel_radius_right], (n_sub, 1))
    turn /= n_sub
    return np.concatenate([np.concatenate([leg, turn]) for _ in range(4)])


def simulate_square(
    true: DiffDriveParams,
    nominal: DiffDriveParams,
    side: float,
    direction: str,
    *,
    rng: np.random.Generator | None = None,
    slip_std: float = 0.0,
) -> np.ndarray:
    """Final true pose ``[x, y, yaw]`` after one UMBmark square (start at the origin, heading +x).

    The wheels follow :func:`square_wheel_program` (its default steps per leg and per turn).
    ``slip_std``: relative random error of each wheel's travel per step (non-systematic errors).
    """
    dphi = square_wheel_program(side, direction, nominal)
    if slip_std > 0:
        if rng is None:
            raise CalibrationError("simulate_square: pass rng when slip_std > 0")
        dphi = dphi * (1.0 + slip_std * rng.standard_normal(dphi.shape))
    return integrate(*body_increments(dphi, true))[-1]


def run_umbmark(
    true: DiffDriveParams,
    nominal: DiffDriveParams,
    side: float = 1.0,
    n_runs: int = 5,
    *,
    rng: np.random.Generator | None = None,
    slip_std: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Return errors ``(n_runs, 2)`` of the cw and of the ccw runs (metres)."""
    cw = np.array(
        [simulate_square(true, nominal, side, "cw", rng=rng, slip_std=slip_std)[:2] for _ in range(n_runs)]
    )
    ccw = np.array(
        [simulate_square(true, nominal, side, "ccw", rng=rng, slip_std=slip_std)[:2] for _ in range(n_runs)]
    )
    return cw, ccw


@dataclass(frozen=True)
class UMBmarkResult:
    """Outcome of UMBmark.

    Attributes
    ----------
    alpha_deg, beta_deg : float — Type A (turn) and Type B (leg curvature) errors
    radius : float — curvature radius of a straight leg, metres (inf if β = 0)
    Ed, Eb : float — wheel-diameter ratio and track-width factor
    corrected : DiffDriveParams
    cg_cw, cg_ccw : (2,) float — centres of gravity of the return errors, metres
    e_max_syst : float — metres
    """

    alpha_deg: float
    beta_deg: float
    radius: float
    Ed: float
    Eb: float
    corrected: DiffDriveParams
    cg_cw: np.ndarray
    cg_ccw: np.ndarray
    e_max_syst: float
    side: float

    def to_dict(self) -> dict:
        return {
            "alpha_deg": self.alpha_deg,
            "beta_deg": self.beta_deg,
            "radius_m": self.radius,
            "Ed": self.Ed,
            "Eb": self.Eb,
            "corrected": self.corrected.to_dict(),
            "cg_cw_m": self.cg_cw.tolist(),
            "cg_ccw_m": self.cg_ccw.tolist(),
            "e_max_syst_m": self.e_max_syst,
            "side_m": self.side,
        }


def e_max_syst(cw: np.ndarray, ccw: np.ndarray) -> float:
    """Borenstein's measure: the larger distance of the two error centres of gravity from the start."""
    return float(max(np.linalg.norm(np.mean(cw, 0)), np.linalg.norm(np.mean(ccw, 0))))


def umbmark(cw: np.ndarray, ccw: np.ndarray, side: float, nominal: DiffDriveParams) -> UMBmarkResult:
    """Correction factors from the return errors of cw and ccw runs (``(n, 2)`` each, metres).

    Raises
    ------
    CalibrationError
        Empty run sets or non-physical results (errors too large for the first-order model).
    """
    cw = np.asarray(cw, dtype=float).reshape(-1, 2)
    ccw = np.asarray(ccw, dtype=float).reshape(-1, 2)
    if len(cw) == 0 or len(ccw) == 0:
        raise CalibrationError("UMBmark needs at least one cw and one ccw run")
    gcw, gccw = cw.mean(0), ccw.mean(0)
    L = float(side)
    alpha = 0.5 * ((gcw[0] + gccw[0]) / (-4 * L) + (gcw[1] - gccw[1]) / (-4 * L))
    beta = 0.5 * ((gcw[0] - gccw[0]) / (-4 * L) + (gcw[1] + gccw[1]) / (-4 * L))
    b = nominal.track_width
    if abs(beta) < 1e-12:
        R, Ed = float("inf"), 1.0
    else:
        R = (L / 2) / np.sin(beta / 2)
        Ed = (R + b / 2) / (R - b / 2)
    if not (Ed > 0 and abs(alpha) < np.pi / 4):
        raise CalibrationError(
            f"UMBmark: non-physical result (alpha={np.degrees(alpha):.1f} deg, Ed={Ed:.3f})"
        )
    Eb = (np.pi / 2) / (np.pi / 2 - alpha)
    r = nominal.wheel_radius
    corrected = DiffDriveParams(r * 2 / (Ed + 1), r * 2 / (1 / Ed + 1), b * Eb, nominal.ticks_per_rev)
    return UMBmarkResult(
        float(np.degrees(alpha)),
        float(np.degrees(beta)),
        float(R),
        float(Ed),
        float(Eb),
        corrected,
        gcw,
        gccw,
        e_max_syst(cw, ccw),
        L,
    )
