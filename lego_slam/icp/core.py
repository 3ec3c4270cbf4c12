"""Production 2D ICP: KD-tree correspondences, one-to-one filtering, rejection, PL-ICP, robust weights.

:func:`icp` moves a ``source`` point set (the new scan Sₙ) onto a ``target``
(the previous scan Sₙ₋₁ or a local map) and returns an
:class:`~lego_slam.icp.result.ICPResult` whose ``T`` maps source points into
the target frame.  The target's KD-tree (and its normals, for point-to-line)
is built once, in :class:`ICPTarget`, and may be reused across calls.

Each iteration

1. moves the source by the current estimate,
2. finds each moved point's nearest target point (``cKDTree``, rejecting
   pairs longer than ``max_distance``),
3. optionally keeps pairs one-to-one (``unique`` or ``mutual``) and only the
   best ``trim_fraction`` of them,
4. weighs residuals with a robust kernel (Huber, Cauchy),
5. solves for the update: closed-form weighted Procrustes for
   point-to-point (:func:`p2p_step`, public so that notebooks can check it
   against numpy's SVD), the linearised 3×3 normal equations of the point-to-line
   distance ``nᵀ(R p + t − q)`` for PL-ICP (Censi 2008),
6. stops when the update is smaller than ``eps_translation``/``eps_rotation``.

A last pass at the final estimate gives the RMSE, inlier fraction,
covariance (residual variance × inverse Gauss–Newton Hessian) and the
degeneracy test: the eigenvalue ratio of the point-to-line constraint
Hessian, which collapses when the scene leaves a direction unconstrained (a
featureless corridor).

Examples
--------
>>> import numpy as np
>>> from lego_slam.core import geometry as geo
>>> t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
>>> src = np.column_stack([3 * np.cos(t), 1.5 * np.sin(3 * t) + np.sin(t)])
>>> dst = geo.transform_points([0.1, -0.05, 0.1], src)
>>> res = icp(src, dst, config=ICPConfig(method="p2p"))
>>> bool(np.abs(res.pose - [0.1, -0.05, 0.1]).max() < 1e-6), res.converged
(True, True)
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ..core.errors import RegistrationError
from .config import ICPConfig
from .result import ICPResult, IterationState
from .target import ICPTarget, as_transform

__all__ = ["ICPTarget", "icp", "as_transform", "p2p_step"]


# --------------------------------------------------------------------------- one iteration's parts
def _match(moved: np.ndarray, target: ICPTarget, cfg: ICPConfig, normals, normal_ok):
    """Correspondences of moved source points.

    Returns ``(src_idx, dst_idx, residual, n_candidates, p, n)``: ``p`` the
    matched moved points, ``n`` their targets' normals (point-to-line) or
    target points (point-to-point).
    """
    d, j = target.tree.query(moved, k=1, distance_upper_bound=cfg.max_distance)
    si = np.flatnonzero(d < np.inf)
    di = j[si]
    dd = d[si]
    n_candidates = len(si)
    if cfg.correspondence == "unique" and len(si):
        order = np.argsort(dd, kind="stable")
        _, first = np.unique(di[order], return_index=True)
        keep = np.sort(order[first])
        si, di, dd = si[keep], di[keep], dd[keep]
    elif cfg.correspondence == "mutual" and len(si):
        _, back = cKDTree(moved).query(target.points[di])
        keep = back == si
        si, di, dd = si[keep], di[keep], dd[keep]
    if normals is not None:
        if not target.all_normals_ok:
            ok = normal_ok[di]
            si, di = si[ok], di[ok]
        p = moved[si]
        n = normals[di]
        r = np.einsum("ij,ij->i", n, p - target.points[di])
    else:
        r = dd
        p = moved[si]
        n = target.points[di]
    if cfg.trim_fraction < 1.0 and len(si) > 3:
        k = max(3, int(np.ceil(cfg.trim_fraction * len(si))))
        if k < len(si):
            keep = np.sort(np.argpartition(np.abs(r), k - 1)[:k])
            si, di, r, p, n = si[keep], di[keep], r[keep], p[keep], n[keep]
    return si, di, r, n_candidates, p, n


def _weights(r: np.ndarray, cfg: ICPConfig) -> np.ndarray:
    if cfg.robust == "none":
        return np.ones(len(r))
    a = np.abs(r) / cfg.robust_scale
    if cfg.robust == "huber":
        return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-300))
    return 1.0 / (1.0 + a * a)  # cauchy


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
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s], [s, c]])
    return theta, R, mq - R @ mp


_p2p_step = p2p_step  # the former private name (tests/test_icp.py imports it)


def _p2l_system(p: np.ndarray, n: np.ndarray, r: np.ndarray, w: np.ndarray | None, centre: np.ndarray):
    """Normal equations ``H δ = −g`` of the point-to-line residuals about ``centre`` (``w``: weights or None)."""
    d = p - centre
    J = np.empty((len(p), 3))
    J[:, :2] = n
    J[:, 2] = n[:, 1] * d[:, 0] - n[:, 0] * d[:, 1]
    Jw = J if w is None else J * w[:, None]
    return Jw.T @ J, Jw.T @ r


def _solve(H: np.ndarray, g: np.ndarray) -> tuple[float, float, float]:
    """``−H⁻¹ g`` for a symmetric 3×3 ``H`` (Cramer's rule; minimum-norm least squares when singular)."""
    (a, b, c), (_, e, f), (_, _, i) = H.tolist()
    g0, g1, g2 = g.tolist()
    A = e * i - f * f
    B = c * f - b * i
    C = b * f - c * e
    det = a * A + b * B + c * C
    scale = max(abs(a), abs(e), abs(i), 1e-300)
    if abs(det) <= 1e-9 * scale**3:
        # (nearly) singular, e.g. a corridor: no step along the unconstrained direction
        x = -np.linalg.lstsq(H, g, rcond=1e-6)[0]
        return float(x[0]), float(x[1]), float(x[2])
    E = a * i - c * c
    F = b * c - a * f
    I_ = a * e - b * b
    return (
        -(A * g0 + B * g1 + C * g2) / det,
        -(B * g0 + E * g1 + F * g2) / det,
        -(C * g0 + F * g1 + I_ * g2) / det,
    )


def _p2p_hessian(p: np.ndarray, w: np.ndarray, centre: np.ndarray) -> np.ndarray:
    d = p - centre
    H = np.zeros((3, 3))
    sw = w.sum()
    H[0, 0] = H[1, 1] = sw
    H[0, 2] = H[2, 0] = -(w @ d[:, 1])
    H[1, 2] = H[2, 1] = w @ d[:, 0]
    H[2, 2] = w @ (d[:, 0] ** 2 + d[:, 1] ** 2)
    return H


# --------------------------------------------------------------------------- the loop
def _iterate(src, tgt, R, t, cfg, normals, normal_ok, eps_t, eps_r, max_it, states, stride, prior=None):
    """ICP iterations on ``src`` from ``(R, t)``; returns the estimate, counts and the last matches."""
    converged = False
    reason = ""
    prev_rmse = np.inf
    iterations = 0
    last = None
    yaw = math.atan2(R[1, 0], R[0, 0])
    tx, ty = float(t[0]), float(t[1])
    weighted = cfg.robust != "none"
    step = (np.inf, np.inf)
    for it in range(1, max_it + 1):
        c, s = math.cos(yaw), math.sin(yaw)
        moved = src @ np.array([[c, s], [-s, c]])
        moved += (tx, ty)
        si, di, r, n_cand, p, n = _match(moved, tgt, cfg, normals, normal_ok)
        if len(si) < cfg.min_points:
            reason = f"only {len(si)} correspondences within {cfg.max_distance} m (need {cfg.min_points})"
            break
        iterations = it
        last = (si, di)
        if states is not None or cfg.eps_error > 0:
            rmse = float(np.sqrt(np.mean(r * r)))
        if states is not None:
            Tk = np.eye(3)
            Tk[:2, :2], Tk[:2, 2] = [[c, -s], [s, c]], (tx, ty)
            states.append(IterationState(Tk, si * stride, di.copy(), rmse, n_cand))
        w = _weights(r, cfg) if weighted else None
        if cfg.method == "p2p":
            theta, Rs, ts = p2p_step(p, n, w)
            cen = p.mean(0)
            shift = math.hypot(*(Rs @ cen + ts - cen))
        else:
            centre = p.mean(0)
            H, g = _p2l_system(p, n, r, w, centre)
            if prior is not None:
                H, g = _add_prior(H, g, prior, tx, ty, yaw, centre)
            dx, dy, theta = _solve(H, g)
            cs, sn = math.cos(theta), math.sin(theta)
            Rs = np.array([[cs, -sn], [sn, cs]])
            ts = centre + (dx, dy) - Rs @ centre
            shift = math.hypot(dx, dy)  # the update's motion of the matched points' centroid
        cs, sn = math.cos(theta), math.sin(theta)
        tx, ty = cs * tx - sn * ty + float(ts[0]), sn * tx + cs * ty + float(ts[1])
        yaw += theta
        step = (shift, abs(theta))
        if shift < eps_t and abs(theta) < eps_r:
            converged = True
            break
        if cfg.eps_error > 0:
            if abs(prev_rmse - rmse) < cfg.eps_error:
                converged = True
                break
            prev_rmse = rmse
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]]), np.array([tx, ty]), iterations, converged, reason, last, step


def _add_prior(H, g, prior, tx, ty, yaw, centre):
    """Add a Gaussian prior on the pose ``[x, y, yaw]`` to point-to-line normal equations about ``centre``."""
    pose, info = prior
    e = np.array([tx - pose[0], ty - pose[1], (yaw - pose[2] + math.pi) % (2 * math.pi) - math.pi])
    # d pose / d (dx, dy, theta) of the update about the centre
    A = np.array([[1.0, 0.0, -(ty - centre[1])], [0.0, 1.0, tx - centre[0]], [0.0, 0.0, 1.0]])
    AtI = A.T @ info
    return H + AtI @ A, g + AtI @ e


def icp(
    source: ArrayLike,
    target: ArrayLike | ICPTarget,
    init: ArrayLike | None = None,
    config: ICPConfig | None = None,
    *,
    history: bool = False,
    prior: tuple[ArrayLike, ArrayLike] | None = None,
) -> ICPResult:
    """Register ``source`` onto ``target``.

    With ``config.coarse_stride > 1`` the first iterations use every
    ``coarse_stride``-th source point until the update falls below
    ``config.coarse_eps``; the remaining iterations use all points.

    Parameters
    ----------
    source : (N, 2) float
        Points of the new scan Sₙ (metres, source frame).
    target : (M, 2) float or ICPTarget
        Points of the previous scan Sₙ₋₁ or of a local map (target frame).
    init : None, (3,) or (3, 3)
        Initial guess of the source pose in the target frame.
    config : ICPConfig, optional
    history : bool
        Record every iteration's transform and correspondences.
    prior : (pose (3,), information (3, 3)), optional
        Point-to-line only: a Gaussian prior on the result ``[dx, dy, yaw]``
        (e.g. the wheel-odometry prediction) added to every Gauss–Newton step.
        The information matrix is in units of the point-to-line cost, i.e.
        ``σ_scan² · Σ_prior⁻¹``.  The reported covariance and degeneracy test
        use the scan alone.

    Returns
    -------
    ICPResult
        ``T`` maps source points into the target frame.

    Raises
    ------
    RegistrationError
        Fewer than ``config.min_points`` points in the source or the target.
    """
    cfg = config or ICPConfig()
    src = np.asarray(source, dtype=float).reshape(-1, 2)
    tgt = target if isinstance(target, ICPTarget) else ICPTarget(target)
    if len(src) < cfg.min_points or len(tgt) < cfg.min_points:
        raise RegistrationError(
            f"ICP needs at least {cfg.min_points} points in each set, got {len(src)} source "
            f"and {len(tgt)} target points"
        )
    T = as_transform(init)
    R, t = T[:2, :2].copy(), T[:2, 2].copy()
    normals = normal_ok = None
    if cfg.method == "p2l":
        normals, normal_ok = tgt.normals(cfg.normal_k, cfg.normal_radius, cfg.normal_flatness)
    states: list[IterationState] | None = [] if history else None
    iterations = 0
    if prior is not None:
        prior = (
            np.asarray(prior[0], dtype=float).reshape(3),
            np.asarray(prior[1], dtype=float).reshape(3, 3),
        )
    stride = cfg.coarse_stride
    # the coarse stage sees 1/stride of the points: scale the prior with it
    pr = None if prior is None else (prior[0], prior[1] / stride)
    coarse = stride > 1 and len(src) >= 4 * stride * cfg.min_points
    remaining = cfg.max_iterations
    if coarse:
        eps = max(cfg.coarse_eps, cfg.eps_translation)
        epsr = max(cfg.coarse_eps, cfg.eps_rotation)
        R, t, iterations, _, _, _, _ = _iterate(
            src[::stride],
            tgt,
            R,
            t,
            cfg,
            normals,
            normal_ok,
            eps,
            epsr,
            cfg.max_iterations,
            states,
            stride,
            pr,
        )
        remaining = max(cfg.max_iterations - iterations, 1)
        if cfg.fine_iterations > 0:
            remaining = min(remaining, cfg.fine_iterations)
    R, t, n_fine, converged, reason, last, step = _iterate(
        src,
        tgt,
        R,
        t,
        cfg,
        normals,
        normal_ok,
        cfg.eps_translation,
        cfg.eps_rotation,
        remaining,
        states,
        1,
        prior,
    )
    iterations += n_fine
    if coarse and cfg.fine_iterations > 0 and not converged and not reason and n_fine == remaining:
        # the capped fine stage counts as converged once its updates are below the coarse tolerance
        converged = step[0] < cfg.coarse_eps and step[1] < cfg.coarse_eps
    T = np.eye(3)
    T[:2, :2], T[:2, 2] = R, t
    return _finish(src, tgt, T, cfg, iterations, converged, reason, states, last if converged else None)


def _finish(src, tgt, T, cfg, iterations, converged, reason, states, last) -> ICPResult:
    """Quality, covariance and degeneracy of the final estimate.

    ``last``: the correspondences of the final iteration; after convergence
    the update was below the tolerances, so they are re-evaluated at ``T``
    instead of searching again.
    """
    normals, normal_ok = tgt.normals(cfg.normal_k, cfg.normal_radius, cfg.normal_flatness)
    if last is not None:
        si, di = last
        p = src[si] @ T[:2, :2].T + T[:2, 2]
        if cfg.method == "p2l":
            r = np.einsum("ij,ij->i", normals[di], p - tgt.points[di])
        else:
            r = np.linalg.norm(p - tgt.points[di], axis=1)
    else:
        moved = src @ T[:2, :2].T + T[:2, 2]
        si, di, r, _, p, _ = _match(moved, tgt, cfg, normals if cfg.method == "p2l" else None, normal_ok)
    nan3 = np.full((3, 3), np.nan)
    if len(si) < max(cfg.min_points, 4):
        why = reason or f"only {len(si)} correspondences at the final estimate (need {cfg.min_points})"
        return ICPResult(
            T, iterations, False, np.nan, len(si) / len(src), len(si), nan3, nan3, 0.0, True, why, cfg, states
        )
    w = _weights(r, cfg)
    centre = w @ p / w.sum()
    rmse = float(np.sqrt(np.mean(r * r)))
    # constraint Hessian from the target's lines, whatever the metric
    wl = None if cfg.robust == "none" else w
    if cfg.method == "p2l":
        Hl, _ = _p2l_system(p, normals[di], r, wl, centre)
    else:
        ok = normal_ok[di]
        Hl, _ = _p2l_system(p[ok], normals[di][ok], r[ok], w[ok], centre)
    spread = float(np.sqrt(np.mean(np.sum((p - centre) ** 2, axis=1)))) or 1.0
    S = np.diag([1.0, 1.0, 1.0 / spread])
    Hn = S @ Hl @ S / max(len(si), 1)
    eig = np.linalg.eigvalsh(Hn)
    condition = float(eig[0] / eig[-1]) if eig[-1] > 0 else 0.0
    degenerate = condition < cfg.degeneracy_threshold
    if degenerate and not reason:
        reason = (
            f"degenerate geometry: constraint eigenvalue ratio {condition:.2e} below "
            f"{cfg.degeneracy_threshold:g} (e.g. a featureless corridor)"
        )
    # covariance of [dx, dy, yaw]
    if cfg.method == "p2l":
        H = Hl
        dof = max(len(r) - 3, 1)
    else:
        H = _p2p_hessian(p, w, centre)
        dof = max(2 * len(r) - 3, 1)
    sigma2 = float(w @ (r * r)) / dof
    try:
        cov_local = sigma2 * np.linalg.inv(H)
    except np.linalg.LinAlgError:
        cov_local = nan3.copy()
    # local perturbation (about the centre, target frame) -> pose parameters of T
    tx, ty = T[0, 2] - centre[0], T[1, 2] - centre[1]
    A = np.array([[1.0, 0.0, -ty], [0.0, 1.0, tx], [0.0, 0.0, 1.0]])
    cov = A @ cov_local @ A.T
    return ICPResult(
        T=T,
        iterations=iterations,
        converged=converged,
        rmse=rmse,
        inlier_fraction=len(si) / len(src),
        n_inliers=len(si),
        covariance=cov,
        hessian=Hn,
        condition=condition,
        degenerate=degenerate,
        reason=reason,
        config=cfg,
        history=states,
    )
