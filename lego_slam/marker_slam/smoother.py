"""A smoother over all camera poses against a fixed marker map: corners + a constant-velocity prior.

Per-frame PnP (:func:`.localize.localize`) is nearly degenerate where a frame
sees few markers, or markers on one horizontal line (the kit's room: every
marker at one height, on the camera's horizon): the pose slides along a
one-parameter family that hardly changes the image — a camera raised by
``δh`` and pitched down by ``δh / D`` sees markers at distance ``D`` almost
unchanged, and a face-on marker orbited by the camera barely changes.  The
camera does not jump between frames.  :func:`smooth_localization` solves for
*all* located frames at once (6 DOF each, ``R = R0 exp(ω)``, ``t = t0 + R0 v``)
by minimising

* the corner reprojection errors (pixels, Huber weights) of every inlier
  sighting of the per-frame solution, and
* a white-noise-acceleration prior over consecutive frames ``a, b, c``::

      r_t = ((t_c − t_b)/Δ_bc − (t_b − t_a)/Δ_ab) / (σ_v √Δ)        (map axes)
      r_ω = (log(R_bᵀ R_c)/Δ_bc − log(R_aᵀ R_b)/Δ_ab) / (σ_ω √Δ)    (camera axes)

  with ``Δ`` the mean of the two intervals (seconds): velocity and turn rate
  change by ``σ`` per √second.

It uses past *and* future frames (a batch smoother, not a filter: a wrong
velocity is not extrapolated).  Gauss–Newton with Levenberg damping, the
analytic sparse Jacobian (right perturbations, ``J_r`` of SO(3)) and a
sparse direct solve of the normal equations (block-banded, 6 × frames).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, diags
from scipy.sparse.linalg import spsolve
from scipy.spatial.transform import Rotation

from .lie import left_jacobian, left_jacobian_inverse
from .lie import skew as _skew
from .localize import Localization
from .markermap import MarkerMap
from .observe import Observations


@dataclass(frozen=True)
class SmootherConfig:
    """Settings of :func:`smooth_localization`.

    Attributes
    ----------
    sigma_velocity : float or (3,) float
        How fast the camera's velocity may change, m/s per √s, per axis of the map frame.
    sigma_rate : float or (3,) float
        How fast its angular velocity may change, rad/s per √s, per axis of the optical
        frame (x: pitch, y: pan, z: roll).
    max_gap : float
        No prior across a longer interval (frames not located between), seconds.
    huber : float
        Corner residuals beyond this are down-weighted (Huber), pixels.
    iterations : int
        Gauss–Newton iterations.
    """

    sigma_velocity: float | tuple[float, float, float] = 0.1
    sigma_rate: float | tuple[float, float, float] = 0.1
    max_gap: float = 1.0
    huber: float = 1.0
    iterations: int = 15


def _jr(phi):
    return np.swapaxes(left_jacobian(phi), -1, -2)  # J_r(φ) = J_l(φ)ᵀ


def _jr_inv(phi):
    return np.swapaxes(left_jacobian_inverse(phi), -1, -2)


class _Smoother:
    def __init__(self, obs, marker_map, loc, sv, sr, max_gap):
        frames = np.flatnonzero(loc.located)
        self.frames, C = frames, len(frames)
        self.C = C
        col = -np.ones(obs.n_frames, int)
        col[frames] = np.arange(C)
        mc = marker_map.corners()
        by_id = {int(i): mc[k] for k, i in enumerate(marker_map.ids)}
        use = np.flatnonzero(~loc.outlier & np.isin(obs.ids, marker_map.ids) & (col[obs.frame] >= 0))
        self.sc = col[obs.frame[use]]
        self.X = np.array([by_id[int(i)] for i in obs.ids[use]]).reshape(-1, 4, 3)
        self.x_obs = obs.normalized()[use]
        self.focal = np.array([obs.camera.K[0, 0], obs.camera.K[1, 1]])
        T0 = loc.T_map_cam[frames]
        self.R0, self.t0 = T0[:, :3, :3], T0[:, :3, 3]
        dt = np.diff(loc.stamps[frames])
        ok = (dt[:-1] <= max_gap) & (dt[1:] <= max_gap) & (dt[:-1] > 0) & (dt[1:] > 0)
        self.tri = np.flatnonzero(ok)
        self.d01, self.d12 = dt[self.tri], dt[self.tri + 1]
        scale = np.sqrt(0.5 * (self.d01 + self.d12))[:, None]
        self.wt, self.wr = 1.0 / (sv * scale), 1.0 / (sr * scale)  # (n, 3)

    def poses(self, x):
        p = x.reshape(self.C, 6)
        R = self.R0 @ Rotation.from_rotvec(p[:, :3]).as_matrix()
        return p, R, self.t0 + np.einsum("cij,cj->ci", self.R0, p[:, 3:])

    def linearize(self, x, jac=True):
        p, R, t = self.poses(x)
        sc, S, n = self.sc, len(self.sc), len(self.tri)
        Xc = np.einsum("sji,skj->ski", R[sc], self.X - t[sc][:, None])  # Rᵀ (X − t), (S, 4, 3)
        z = Xc[..., 2]
        r_c = (Xc[..., :2] / z[..., None] - self.x_obs) * self.focal  # (S, 4, 2)
        a, b, c = self.tri, self.tri + 1, self.tri + 2
        d01, d12 = self.d01[:, None], self.d12[:, None]
        r_t = ((t[c] - t[b]) / d12 - (t[b] - t[a]) / d01) * self.wt
        Eab = np.swapaxes(R[a], 1, 2) @ R[b]
        Ebc = np.swapaxes(R[b], 1, 2) @ R[c]
        pab, pbc = Rotation.from_matrix(Eab).as_rotvec(), Rotation.from_matrix(Ebc).as_rotvec()
        r_w = (pbc / d12 - pab / d01) * self.wr
        r = np.concatenate([r_c.ravel(), r_t.ravel(), r_w.ravel()])
        if not jac:
            return r, None
        # corners: ∂Xc/∂ω = [Xc]× J_r(ω),  ∂Xc/∂v = −Rᵀ R0
        P = np.zeros((S, 4, 2, 3))
        P[..., 0, 0] = self.focal[0] / z
        P[..., 1, 1] = self.focal[1] / z
        P[..., 0, 2] = -self.focal[0] * Xc[..., 0] / z**2
        P[..., 1, 2] = -self.focal[1] * Xc[..., 1] / z**2
        Jr = _jr(p[:, :3])
        dw = _skew(Xc) @ Jr[sc][:, None]  # (S, 4, 3, 3)
        dv = -(np.swapaxes(R[sc], 1, 2) @ self.R0[sc])[:, None]  # (S, 1, 3, 3)
        Jc = np.concatenate([P @ dw, P @ np.broadcast_to(dv, (S, 4, 3, 3))], -1)  # (S, 4, 2, 6)
        rows = [np.repeat(np.arange(8 * S), 6)]
        cols = [(6 * np.repeat(sc, 8)[:, None] + np.arange(6)).ravel()]
        vals = [Jc.ravel()]
        base = 8 * S
        # translation prior: linear in t, ∂t/∂v = R0
        coef = np.column_stack([1 / d01[:, 0], -(1 / d01[:, 0] + 1 / d12[:, 0]), 1 / d12[:, 0]])  # a, b, c
        for k, cam in enumerate((a, b, c)):
            blk = coef[:, k, None, None] * self.R0[cam] * self.wt[:, :, None]  # (n, 3, 3)
            rr = base + 3 * np.arange(n)[:, None, None] + np.arange(3)[None, :, None]
            cc = 6 * cam[:, None, None] + 3 + np.arange(3)[None, None, :]
            rows.append(np.broadcast_to(rr, (n, 3, 3)).ravel())
            cols.append(np.broadcast_to(cc, (n, 3, 3)).ravel())
            vals.append(blk.ravel())
        # rotation prior: φ_ab = log(R_aᵀ R_b): ∂/∂ω_b = J_r⁻¹(φ) J_r(ω_b), ∂/∂ω_a = −J_r⁻¹(φ) E_abᵀ J_r(ω_a)
        Jia, Jib = _jr_inv(pab), _jr_inv(pbc)
        blocks = {
            "a": -(-Jia @ np.swapaxes(Eab, 1, 2) @ Jr[a]) / d01[:, :, None],
            "b": (-Jib @ np.swapaxes(Ebc, 1, 2) @ Jr[b]) / d12[:, :, None] - (Jia @ Jr[b]) / d01[:, :, None],
            "c": (Jib @ Jr[c]) / d12[:, :, None],
        }
        for cam, key in ((a, "a"), (b, "b"), (c, "c")):
            blk = blocks[key] * self.wr[:, :, None]
            rr = base + 3 * n + 3 * np.arange(n)[:, None, None] + np.arange(3)[None, :, None]
            cc = 6 * cam[:, None, None] + np.arange(3)[None, None, :]
            rows.append(np.broadcast_to(rr, (n, 3, 3)).ravel())
            cols.append(np.broadcast_to(cc, (n, 3, 3)).ravel())
            vals.append(blk.ravel())
        J = coo_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(r), 6 * self.C)
        ).tocsr()
        return r, J


def smooth_localization(
    obs: Observations,
    marker_map: MarkerMap,
    loc: Localization,
    config: SmootherConfig | None = None,
) -> Localization:
    """Jointly refine every located frame of ``loc`` (see the module docstring).

    Parameters
    ----------
    loc : Localization from :func:`.localize.localize` (start poses, inlier sightings)
    config : SmootherConfig — motion prior, Huber threshold, iterations (default ``SmootherConfig()``)

    Returns
    -------
    Localization with the smoothed poses (same located frames, inliers and marker counts)
    """
    config = config or SmootherConfig()
    sv = np.broadcast_to(np.asarray(config.sigma_velocity, float), (3,))
    sr = np.broadcast_to(np.asarray(config.sigma_rate, float), (3,))
    if loc.located.sum() < 3:
        return loc
    prob = _Smoother(obs, marker_map, loc, sv, sr, config.max_gap)
    n_c = 8 * len(prob.sc)
    huber = config.huber

    def cost(r):
        a = np.abs(r[:n_c])
        rob = np.where(a <= huber, 0.5 * a**2, huber * (a - 0.5 * huber))
        return float(rob.sum() + 0.5 * np.sum(r[n_c:] ** 2))

    x = np.zeros(6 * prob.C)
    r, J = prob.linearize(x)
    f0, lam = cost(r), 1e-3
    for _ in range(config.iterations):
        a = np.abs(r)
        w = np.ones_like(r)
        w[:n_c] = np.where(a[:n_c] <= huber, 1.0, huber / np.maximum(a[:n_c], 1e-12))
        H = (J.T @ diags(w) @ J).tocsc()
        g = J.T @ (w * r)
        dh = H.diagonal()
        while True:
            dx = -spsolve(H + diags(lam * np.maximum(dh, 1e-9)), g)
            r1, _ = prob.linearize(x + dx, jac=False)
            f1 = cost(r1)
            if np.isfinite(f1) and f1 < f0:
                x, lam = x + dx, max(lam / 10, 1e-9)
                break
            lam *= 10
            if lam > 1e6:
                break
        if lam > 1e6 or abs(f0 - f1) < 1e-9 * max(f0, 1.0):
            if np.isfinite(f1) and f1 < f0:
                f0 = f1
            break
        f0 = f1
        r, J = prob.linearize(x)
    _, R, t = prob.poses(x)
    T_out = loc.T_map_cam.copy()
    T_out[prob.frames, :3, :3], T_out[prob.frames, :3, 3] = R, t
    rc = prob.linearize(x, jac=False)[0][:n_c].reshape(-1, 4, 2)
    e2 = np.mean(np.sum(rc**2, axis=2), axis=1)
    rms = np.full(len(loc.stamps), np.nan)
    sums = np.bincount(prob.sc, weights=e2, minlength=prob.C)
    counts = np.bincount(prob.sc, minlength=prob.C)
    has = counts > 0
    rms[prob.frames[has]] = np.sqrt(sums[has] / counts[has])
    return Localization(loc.stamps, T_out, loc.n_markers.copy(), rms, loc.outlier.copy(), loc.T_base_cam)
