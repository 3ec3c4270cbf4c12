"""The odometry motion model of Probabilistic Robotics (Thrun, Burgard, Fox 2005, §5.4).

Odometry reports the robot moved from ``x̄_{t-1}`` to ``x̄_t`` (both in the
odometry frame).  The model splits that motion into a rotation ``δrot1``
towards the new position, a translation ``δtrans`` and a final rotation
``δrot2``; each is corrupted by zero-mean Gaussian noise whose *variance*
mixes rotation and translation through four parameters:

* ``α1`` rotation noise from rotation (rad²/rad²),
* ``α2`` rotation noise from translation (rad²/m²),
* ``α3`` translation noise from translation (m²/m²),
* ``α4`` translation noise from rotation (m²/rad²).

:func:`sample_motion_model_odometry` draws poses (Table 5.6): repeated over
many steps it produces the familiar banana-shaped clouds.
:func:`motion_model_odometry` is the likelihood ``p(x_t | u_t, x_{t-1})``
(Table 5.5): the product of three Gaussian densities of the rotation and
translation differences.

Following the book, the likelihood evaluates the variances at the
*hypothesised* motion (``variance_from="hypothesis"``); with
``variance_from="measured"`` they are taken from the odometry reading, which
makes the likelihood exactly the density that the sampler draws the three
``δ̂`` from (used by the tests to check the two against each other).
Poses are ``[x, y, θ]`` (metres, radians), shape ``(..., 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import geometry as geo


@dataclass(frozen=True)
class OdometryAlphas:
    """The α1..α4 noise parameters (dimensionless variance ratios, see the module docstring)."""

    a1: float = 0.01
    a2: float = 0.01
    a3: float = 0.01
    a4: float = 0.01

    def __iter__(self):
        return iter((self.a1, self.a2, self.a3, self.a4))


def _alphas(alphas) -> tuple[float, float, float, float]:
    a = tuple(float(v) for v in alphas)
    if len(a) != 4 or any(v < 0 for v in a):
        raise ValueError(f"need four non-negative alphas, got {alphas!r}")
    return a  # type: ignore[return-value]


def decompose(x_prev: np.ndarray, x_t: np.ndarray, *, min_trans: float = 1e-9) -> np.ndarray:
    """``(..., 3)`` ``[δrot1, δtrans, δrot2]`` of the motion ``x_prev → x_t``.

    For a pure rotation (``δtrans < min_trans``) ``δrot1 = 0`` and all the
    turn goes into ``δrot2`` (the book's atan2 would be undefined).

    Examples
    --------
    >>> decompose(np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, np.pi / 2])).round(6).tolist()
    [0.785398, 1.414214, 0.785398]
    """
    x_prev = np.asarray(x_prev, dtype=float)
    x_t = np.asarray(x_t, dtype=float)
    dx = x_t[..., 0] - x_prev[..., 0]
    dy = x_t[..., 1] - x_prev[..., 1]
    trans = np.hypot(dx, dy)
    rot1 = np.where(trans < min_trans, 0.0, geo.wrap_angle(np.arctan2(dy, dx) - x_prev[..., 2]))
    rot2 = geo.wrap_angle(x_t[..., 2] - x_prev[..., 2] - rot1)
    return np.stack(np.broadcast_arrays(rot1, trans, rot2), -1)


def delta_variances(delta: np.ndarray, alphas) -> np.ndarray:
    """``(..., 3)`` variances of ``δrot1, δtrans, δrot2`` for motions ``delta`` ``(..., 3)``."""
    a1, a2, a3, a4 = _alphas(alphas)
    r1, tr, r2 = delta[..., 0], delta[..., 1], delta[..., 2]
    return np.stack([a1 * r1**2 + a2 * tr**2, a3 * tr**2 + a4 * (r1**2 + r2**2), a1 * r2**2 + a2 * tr**2], -1)


def compose_delta(x_prev: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Apply ``[δrot1, δtrans, δrot2]`` ``(..., 3)`` to poses ``x_prev``."""
    x_prev = np.asarray(x_prev, dtype=float)
    h = x_prev[..., 2] + delta[..., 0]
    return np.stack(
        [
            x_prev[..., 0] + delta[..., 1] * np.cos(h),
            x_prev[..., 1] + delta[..., 1] * np.sin(h),
            geo.wrap_angle(h + delta[..., 2]),
        ],
        -1,
    )


def sample_motion_model_odometry(
    u: tuple[np.ndarray, np.ndarray],
    x: np.ndarray,
    alphas,
    rng: np.random.Generator,
    n: int | None = None,
) -> np.ndarray:
    """Draw ``x_t ~ p(x_t | u_t, x_{t-1})`` (Probabilistic Robotics, Table 5.6).

    Parameters
    ----------
    u : (x̄_{t-1}, x̄_t)
        Two odometry poses ``(3,)``.
    x : (3,) or (P, 3) float
        The previous pose(s) (e.g. a particle set).
    alphas : four floats or OdometryAlphas
    rng : numpy.random.Generator
    n : int, optional
        Number of draws from a single ``x`` (returns ``(n, 3)``).

    Returns
    -------
    (P, 3) or (n, 3) or (3,) float
    """
    xb0, xb1 = (np.asarray(v, dtype=float).reshape(3) for v in u)
    delta = decompose(xb0, xb1)
    var = delta_variances(delta, alphas)
    x = np.asarray(x, dtype=float)
    if n is not None:
        x = np.broadcast_to(x.reshape(3), (int(n), 3))
    noise = rng.standard_normal(x.shape[:-1] + (3,)) * np.sqrt(var)
    hat = delta - noise
    return compose_delta(x, hat)


def _normal_pdf(e: np.ndarray, var: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.exp(-0.5 * e**2 / var) / np.sqrt(2.0 * np.pi * var)
    # zero variance: a delta function (density 0 unless the error is 0)
    return np.where(var > 0, p, np.where(e == 0, np.inf, 0.0))


def motion_model_odometry(
    x_t: np.ndarray,
    u: tuple[np.ndarray, np.ndarray],
    x_prev: np.ndarray,
    alphas,
    *,
    variance_from: str = "hypothesis",
) -> np.ndarray:
    """Likelihood ``p(x_t | u_t, x_{t-1})`` (Probabilistic Robotics, Table 5.5).

    Parameters
    ----------
    x_t : (..., 3) float
        Hypothesised poses.
    u : (x̄_{t-1}, x̄_t)
        The odometry reading.
    x_prev : (3,) or (..., 3) float
    variance_from : {"hypothesis", "measured"}
        Evaluate the noise variances at the hypothesised motion (the book) or
        at the odometry reading.

    Returns
    -------
    (...,) float
        Product of the three densities (a density over ``δrot1, δtrans, δrot2``;
        divide by ``δtrans`` for a density over ``(x, y, θ)``).
    """
    if variance_from not in ("hypothesis", "measured"):
        raise ValueError(f"variance_from must be 'hypothesis' or 'measured', got {variance_from!r}")
    xb0, xb1 = (np.asarray(v, dtype=float).reshape(3) for v in u)
    d = decompose(xb0, xb1)
    dh = decompose(np.asarray(x_prev, dtype=float), np.asarray(x_t, dtype=float))
    var = delta_variances(dh if variance_from == "hypothesis" else np.broadcast_to(d, dh.shape), alphas)
    e = np.stack(
        [geo.wrap_angle(d[0] - dh[..., 0]), d[1] - dh[..., 1], geo.wrap_angle(d[2] - dh[..., 2])], -1
    )
    return np.prod(_normal_pdf(e, var), axis=-1)


def propagate_particles(
    odometry: np.ndarray,
    alphas,
    rng: np.random.Generator,
    n_particles: int = 500,
    *,
    x0: np.ndarray | None = None,
    keep_every: int = 1,
) -> list[np.ndarray]:
    """Push a particle cloud through a sequence of odometry poses ``(N, 3)``.

    Returns the cloud ``(n_particles, 3)`` after every ``keep_every``-th step
    (and the last), starting with the initial cloud: the growing bananas.
    """
    odometry = np.asarray(odometry, dtype=float)
    start = odometry[0] if x0 is None else np.asarray(x0, dtype=float)
    cloud = np.broadcast_to(start, (n_particles, 3)).copy()
    out = [cloud.copy()]
    for k in range(1, len(odometry)):
        cloud = sample_motion_model_odometry((odometry[k - 1], odometry[k]), cloud, alphas, rng)
        if k % keep_every == 0 or k == len(odometry) - 1:
            out.append(cloud.copy())
    return out
