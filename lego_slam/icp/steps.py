"""One ICP update by least squares: the rigid motion that best explains the current matches.

Two error metrics, one function each:

* :func:`p2p_step` — point-to-point: minimise ``Σ w ‖R p + t − q‖²``.  In 2D the
  SVD of the report's Listing 1 has a closed form (an ``atan2``), so no SVD is needed.
* :func:`p2l_step` — point-to-line (Censi 2008): minimise ``Σ w (nᵀ(R p + t − q))²``,
  the distance of each moved source point to the *line* through its target point.
  Linearised about the matched points' centroid it is a 3×3 system ``H δ = −g``
  in ``δ = [dx, dy, dθ]``, solved by :func:`solve3`.

:func:`p2l_system` and :func:`p2p_hessian` are also the Hessians the final
covariance of :func:`lego_slam.icp.icp` is built from.

The fast loop of :func:`lego_slam.icp.icp` solves the same steps from sums of
the pairs on plain floats: :func:`p2p_step_sums`, :func:`p2l_step_gram`
(:func:`p2l_system_gram`), :func:`solve3_sym`, and for the final pass the
closed-form symmetric 3×3 eigenvalues and inverse (:func:`eig3_sym`,
:func:`inv3_sym`).

Degenerate geometry (a featureless corridor leaves the motion along it
unconstrained) is handled by *solution remapping* (Zhang, Kaess & Singh 2016):
:func:`remap_degenerate` removes from the normal equations every eigen-direction
whose eigenvalue, relative to the largest, is below a threshold, so the update
has no component along it and the estimate keeps its initial guess (the wheel
odometry prediction) there, or follows a prior where one is given.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.geometry import rot2, wrap_angle

__all__ = [
    "add_prior",
    "eig3_sym",
    "inv3_sym",
    "p2l_step",
    "p2l_step_gram",
    "p2l_system",
    "p2l_system_gram",
    "p2p_hessian",
    "p2p_step",
    "p2p_step_sums",
    "remap_degenerate",
    "solve3",
    "solve3_sym",
    "spread_scale",
]


def p2p_step(
    p: np.ndarray, q: np.ndarray, w: np.ndarray | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """Weighted least-squares rigid motion ``q ≈ R p + t`` of paired 2D points (one point-to-point step).

    In 2D the SVD of the cross-covariance has a closed form: the angle is
    ``atan2(Σ w (a × b), Σ w (a · b))`` over centred points, the same proper
    rotation that ``R = Vhᵀ Uᵀ`` with the reflection fix gives.

    Parameters
    ----------
    p, q : (N, 2) float
        Paired points: row ``i`` of ``p`` belongs to row ``i`` of ``q`` (metres).
    w : (N,) float, optional
        Non-negative weights, not all zero (default: all 1).

    Returns
    -------
    theta : float
        Rotation angle, radians.
    R : (2, 2) float
        The rotation.
    t : (2,) float
        The translation, metres.

    Examples
    --------
    >>> import numpy as np
    >>> p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> q = p @ np.array([[0.0, -1.0], [1.0, 0.0]]).T + [1.0, 2.0]   # 90° turn, then (1, 2)
    >>> theta, R, t = p2p_step(p, q)
    >>> round(float(np.degrees(theta)), 9), t.round(9).tolist()
    (90.0, [1.0, 2.0])
    """
    if w is None:
        w = np.ones(len(p))
    sw = w.sum()
    mp = w @ p / sw
    mq = w @ q / sw
    a = p - mp
    b = q - mq
    dot = w @ (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    cross = w @ (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    theta = float(np.arctan2(cross, dot))
    R = rot2(theta)
    return theta, R, mq - R @ mp


def p2l_system(
    p: np.ndarray, n: np.ndarray, r: np.ndarray, w: np.ndarray | None, centre: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normal equations ``H δ = −g`` of point-to-line residuals, linearised about ``centre``.

    Parameters
    ----------
    p : (N, 2) float
        Moved source points, metres, target frame.
    n : (N, 2) float
        Unit normals of their target lines.
    r : (N,) float
        Residuals ``nᵀ(p − q)``, metres.
    w : (N,) float or None
        Weights (None: all 1).
    centre : (2,) float
        Point the rotation of ``δ = [dx, dy, dθ]`` turns about, metres.

    Returns
    -------
    H : (3, 3) float
        ``Jᵀ W J``.
    g : (3,) float
        ``Jᵀ W r``.
    """
    d = p - centre
    J = np.empty((len(p), 3))
    J[:, :2] = n
    J[:, 2] = n[:, 1] * d[:, 0] - n[:, 0] * d[:, 1]
    Jw = J if w is None else J * w[:, None]
    return Jw.T @ J, Jw.T @ r


def solve3(H: np.ndarray, g: np.ndarray) -> tuple[float, float, float]:
    """``−H⁻¹ g`` for a symmetric 3×3 ``H`` (Cramer's rule; minimum-norm least squares when singular)."""
    (a, b, c), (_, e, f), (_, _, i) = H.tolist()
    return solve3_sym((a, b, c, e, f, i), tuple(g.tolist()))


def solve3_sym(h: tuple[float, ...], g: tuple[float, float, float]) -> tuple[float, float, float]:
    """:func:`solve3` on plain floats: ``h = (H00, H01, H02, H11, H12, H22)`` (the upper triangle), ``g`` (3,)."""
    a, b, c, e, f, i = h
    g0, g1, g2 = g
    A = e * i - f * f
    B = c * f - b * i
    C = b * f - c * e
    det = a * A + b * B + c * C
    scale = max(abs(a), abs(e), abs(i), 1e-300)
    if abs(det) <= 1e-9 * scale**3:
        # (nearly) singular, e.g. a corridor: no step along the unconstrained direction
        H = np.array([[a, b, c], [b, e, f], [c, f, i]])
        x = -np.linalg.lstsq(H, np.array(g, dtype=float), rcond=1e-6)[0]
        return float(x[0]), float(x[1]), float(x[2])
    E = a * i - c * c
    F = b * c - a * f
    I_ = a * e - b * b
    return (
        -(A * g0 + B * g1 + C * g2) / det,
        -(B * g0 + E * g1 + F * g2) / det,
        -(C * g0 + F * g1 + I_ * g2) / det,
    )


def add_prior(
    H: np.ndarray,
    g: np.ndarray,
    prior: tuple[np.ndarray, np.ndarray],
    pose: tuple[float, float, float],
    centre,
) -> tuple[np.ndarray, np.ndarray]:
    """Add a Gaussian prior on the pose to point-to-line normal equations about ``centre``.

    Parameters
    ----------
    H, g : (3, 3), (3,) float
        The scan's normal equations (:func:`p2l_system`).
    prior : ((3,) float, (3, 3) float)
        Prior pose ``[x, y, yaw]`` and its information matrix, in units of the point-to-line cost.
    pose : (x, y, yaw)
        The current estimate (metres, radians).
    centre : (2,) float
        The linearisation point of ``H, g``.
    """
    prior_pose, info = prior
    tx, ty, yaw = pose
    e = np.array([tx - prior_pose[0], ty - prior_pose[1], wrap_angle(yaw - prior_pose[2])])
    # d pose / d (dx, dy, theta) of the update about the centre
    A = np.array([[1.0, 0.0, -(ty - centre[1])], [0.0, 1.0, tx - centre[0]], [0.0, 0.0, 1.0]])
    AtI = A.T @ info
    return H + AtI @ A, g + AtI @ e


def spread_scale(p: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``diag(1, 1, 1/ρ)`` with ``ρ`` the RMS distance of ``p`` from ``centre``: gives ``dθ`` metres."""
    d = p - centre
    rho = math.sqrt(float(np.mean(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]))) if len(p) else 0.0
    return np.diag([1.0, 1.0, 1.0 / (rho or 1.0)])


def remap_degenerate(
    H: np.ndarray, g: np.ndarray, S: np.ndarray, threshold: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Normal equations restricted to the directions the scan constrains (solution remapping).

    The eigen-decomposition of the scaled Hessian ``S H S`` (``S`` from
    :func:`spread_scale`, so that translation and rotation share units) splits
    the update space into well-constrained directions and degenerate ones,
    whose eigenvalue is below ``threshold`` times the largest.  The scan's
    information and gradient along the degenerate directions are dropped.

    Parameters
    ----------
    H, g : (3, 3), (3,) float
        Normal equations ``H δ = −g`` (:func:`p2l_system`).
    S : (3, 3) float
        Diagonal scaling of ``δ = [dx, dy, dθ]``.
    threshold : float
        Smallest eigenvalue ratio that still counts as constrained.

    Returns
    -------
    H, g : (3, 3), (3,) float
        The restricted normal equations (unchanged when nothing is degenerate).
    step : (3,) float or None
        ``δ`` of the restricted equations with no step along the degenerate
        directions; None when nothing is degenerate.
    """
    Hs = S @ H @ S
    (a, b, c), (_, e, f), (_, _, i) = Hs.tolist()
    trace = a + e + i
    det = a * (e * i - f * f) - b * (b * i - c * f) + c * (b * f - c * e)
    if trace > 0 and det > threshold * trace**3:  # λmin/λmax ≥ det/trace³: surely constrained
        return H, g, None
    lam, V = np.linalg.eigh(Hs)
    bad = lam <= threshold * lam[-1] if lam[-1] > 0 else np.ones(3, bool)
    if not bad.any():
        return H, g, None
    Vf, lf = V[:, ~bad], lam[~bad]
    Si = np.diag(1.0 / np.diag(S))
    Hs = (Vf * lf) @ Vf.T
    gs = Vf @ (Vf.T @ (S @ g))
    step = -(S @ (Vf @ ((Vf.T @ (S @ g)) / lf))) if len(lf) else np.zeros(3)
    return Si @ Hs @ Si, Si @ gs, step


def p2l_step(
    p: np.ndarray,
    n: np.ndarray,
    r: np.ndarray,
    w: np.ndarray | None = None,
    prior: tuple[np.ndarray, np.ndarray, tuple[float, float, float]] | None = None,
    degeneracy: float = 0.0,
) -> tuple[float, np.ndarray, float]:
    """One Gauss–Newton step of point-to-line ICP.

    Parameters
    ----------
    p, n, r, w
        As in :func:`p2l_system`.
    prior : (prior pose (3,), information (3, 3), current pose (x, y, yaw)), optional
        A Gaussian prior on the pose (see :func:`add_prior`).
    degeneracy : float
        When positive, directions whose scaled eigenvalue ratio is below it
        take no step from the scan (:func:`remap_degenerate`); along them the
        estimate keeps its value, or moves towards the prior when one is given.

    Returns
    -------
    theta : float
        Rotation of the update, radians.
    t : (2,) float
        Translation of the update (``q ≈ R(theta) p + t``), metres.
    shift : float
        How far the update moves the matched points' centroid, metres.
    """
    # the same operations as p.mean(0), p2l_system and spread_scale, with p − centre formed once
    m = len(p)
    centre = np.add.reduce(p, axis=0) / m
    d = p - centre
    J = np.empty((m, 3))
    J[:, :2] = n
    J[:, 2] = n[:, 1] * d[:, 0] - n[:, 0] * d[:, 1]
    Jw = J if w is None else J * w[:, None]
    H, g = Jw.T @ J, Jw.T @ r
    step = None
    if degeneracy > 0:
        rho = math.sqrt(float(np.add.reduce(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) / m)) if m else 0.0
        (a, b, c), (_, e, f), (_, _, i) = H.tolist()
        if not _constrained((a, b, c, e, f, i), rho or 1.0, degeneracy):
            H, g, step = remap_degenerate(H, g, np.diag([1.0, 1.0, 1.0 / (rho or 1.0)]), degeneracy)
    if prior is not None:
        H, g = add_prior(H, g, prior[:2], prior[2], centre)
        step = None
    dx, dy, theta = solve3(H, g) if step is None else (float(step[0]), float(step[1]), float(step[2]))
    cs, sn = math.cos(theta), math.sin(theta)
    R = np.array([[cs, -sn], [sn, cs]])
    t = centre + (dx, dy) - R @ centre
    return theta, t, math.hypot(dx, dy)


def p2p_step_sums(
    n: int, sp: tuple[float, float], sq: tuple[float, float], pq: list[list[float]]
) -> tuple[float, float, float, float]:
    """:func:`p2p_step` without weights, from the sums of the paired points (plain floats, no arrays).

    The centred cross-covariance is ``Σ p qᵀ − n m_p m_qᵀ``, so one product
    ``pᵀ q`` and two sums give the step.

    Parameters
    ----------
    n : int
        Number of pairs (positive).
    sp, sq : (2,) float
        ``Σ p`` and ``Σ q``, metres.
    pq : (2, 2) float
        ``Σ p qᵀ`` (``pq[a][b] = Σ p_a q_b``), m².

    Returns
    -------
    theta : float
        Rotation of the update, radians.
    tx, ty : float
        Its translation (``q ≈ R(theta) p + t``), metres.
    shift : float
        How far the update moves the centroid of ``p``, metres.
    """
    mp0, mp1 = sp[0] / n, sp[1] / n
    mq0, mq1 = sq[0] / n, sq[1] / n
    (xx, xy), (yx, yy) = pq
    dot = (xx - n * mp0 * mq0) + (yy - n * mp1 * mq1)
    cross = (xy - n * mp0 * mq1) - (yx - n * mp1 * mq0)
    theta = math.atan2(cross, dot)
    cs, sn = math.cos(theta), math.sin(theta)
    return theta, mq0 - (cs * mp0 - sn * mp1), mq1 - (sn * mp0 + cs * mp1), math.hypot(mq0 - mp0, mq1 - mp1)


def p2l_system_gram(G: list[list[float]]) -> tuple[tuple, tuple, tuple[float, float], float]:
    """:func:`p2l_system` (no weights) about the points' centroid, from the Gram matrix of the pairs.

    Parameters
    ----------
    G : (7, 7) float
        ``Wᵀ W`` for the rows ``W = [1, pₓ, p_y, nₓ, n_y, n_y pₓ − nₓ p_y, r]`` of
        the pairs: moved source point ``p`` (metres), unit normal ``n`` of its
        target line, residual ``r = nᵀ(p − q)`` (metres).

    Returns
    -------
    h : (6,) float
        Upper triangle ``(H00, H01, H02, H11, H12, H22)`` of ``H = Jᵀ J``.
    g : (3,) float
        ``Jᵀ r``.
    centre : (2,) float
        The centroid the rotation turns about, metres.
    rho : float
        RMS distance of the points from it, metres (1 when zero; :func:`spread_scale`).
    """
    k = G[0][0]
    c0, c1 = G[0][1] / k, G[0][2] / k
    rho2 = (G[1][1] + G[2][2]) / k - (c0 * c0 + c1 * c1)
    rho = math.sqrt(rho2) if rho2 > 0 else 0.0
    n00, n01, n11 = G[3][3], G[3][4], G[4][4]
    n0u, n1u, uu = G[3][5], G[4][5], G[5][5]
    n0r, n1r, ur = G[3][6], G[4][6], G[5][6]
    # J3 = n_y (pₓ − c₀) − nₓ (p_y − c₁) = u − (c₀ n_y − c₁ nₓ)
    h02 = n0u - c0 * n01 + c1 * n00
    h12 = n1u - c0 * n11 + c1 * n01
    h22 = uu - 2.0 * (c0 * n1u - c1 * n0u) + (c0 * c0 * n11 - 2.0 * c0 * c1 * n01 + c1 * c1 * n00)
    g2 = ur - c0 * n1r + c1 * n0r
    return (n00, n01, h02, n11, h12, h22), (n0r, n1r, g2), (c0, c1), (rho or 1.0)


def _constrained(h: tuple, rho: float, threshold: float) -> bool:
    """The quick test of :func:`remap_degenerate` on floats: ``S H S`` surely has no weak direction."""
    a, b, c, e, f, i = h
    ir = 1.0 / rho
    c, f, i = c * ir, f * ir, (i * ir) * ir
    trace = a + e + i
    det = a * (e * i - f * f) - b * (b * i - c * f) + c * (b * f - c * e)
    return trace > 0 and det > threshold * trace**3


def p2l_step_gram(
    G: list[list[float]],
    prior: tuple[np.ndarray, np.ndarray, tuple[float, float, float]] | None = None,
    degeneracy: float = 0.0,
) -> tuple[float, float, float, float]:
    """:func:`p2l_step` without weights, from the Gram matrix of the pairs (:func:`p2l_system_gram`).

    Returns
    -------
    theta : float
        Rotation of the update, radians.
    tx, ty : float
        Its translation, metres.
    shift : float
        How far the update moves the matched points' centroid, metres.
    """
    h, g, (c0, c1), rho = p2l_system_gram(G)
    step = None
    if (degeneracy > 0 and not _constrained(h, rho, degeneracy)) or prior is not None:
        a, b, c, e, f, i = h
        H, gv = np.array([[a, b, c], [b, e, f], [c, f, i]]), np.array(g)
        if degeneracy > 0:
            H, gv, step = remap_degenerate(H, gv, np.diag([1.0, 1.0, 1.0 / rho]), degeneracy)
        if prior is not None:
            H, gv = add_prior(H, gv, prior[:2], prior[2], (c0, c1))
            step = None
        h = (H[0, 0], H[0, 1], H[0, 2], H[1, 1], H[1, 2], H[2, 2])
        g = (gv[0], gv[1], gv[2])
    dx, dy, theta = solve3_sym(h, g) if step is None else (float(step[0]), float(step[1]), float(step[2]))
    cs, sn = math.cos(theta), math.sin(theta)
    return theta, c0 + dx - (cs * c0 - sn * c1), c1 + dy - (sn * c0 + cs * c1), math.hypot(dx, dy)


def eig3_sym(h: tuple[float, ...]) -> tuple[float, float, float]:
    """Eigenvalues, ascending, of the symmetric 3×3 ``h = (H00, H01, H02, H11, H12, H22)`` (closed form).

    The trigonometric solution of the characteristic cubic (Smith 1961):
    accurate to rounding relative to the largest eigenvalue, as LAPACK's.
    """
    a, b, c, e, f, i = h
    off = b * b + c * c + f * f
    if off == 0.0:
        lo, mid, hi = sorted((a, e, i))
        return lo, mid, hi
    q = (a + e + i) / 3.0
    p = math.sqrt(((a - q) ** 2 + (e - q) ** 2 + (i - q) ** 2 + 2.0 * off) / 6.0)
    a, e, i = (a - q) / p, (e - q) / p, (i - q) / p
    b, c, f = b / p, c / p, f / p
    r = 0.5 * (a * (e * i - f * f) - b * (b * i - c * f) + c * (b * f - c * e))
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    hi = q + 2.0 * p * math.cos(phi)
    lo = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return lo, 3.0 * q - hi - lo, hi


def inv3_sym(h: tuple[float, ...]) -> tuple[float, ...] | None:
    """Inverse of the symmetric 3×3 ``h`` (upper triangle, as :func:`eig3_sym`), or None when singular."""
    a, b, c, e, f, i = h
    A = e * i - f * f
    B = c * f - b * i
    C = b * f - c * e
    det = a * A + b * B + c * C
    if det == 0.0 or not math.isfinite(det):
        return None
    return A / det, B / det, C / det, (a * i - c * c) / det, (b * c - a * f) / det, (a * e - b * b) / det


def p2p_hessian(p: np.ndarray, w: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Gauss–Newton Hessian ``(3, 3)`` of the point-to-point cost about ``centre`` (for the covariance)."""
    d = p - centre
    H = np.zeros((3, 3))
    sw = w.sum()
    H[0, 0] = H[1, 1] = sw
    H[0, 2] = H[2, 0] = -(w @ d[:, 1])
    H[1, 2] = H[2, 1] = w @ d[:, 0]
    H[2, 2] = w @ (d[:, 0] ** 2 + d[:, 1] ** 2)
    return H
