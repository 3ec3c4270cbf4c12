"""Bundle adjustment of marker poses and camera poses on the reprojection error of marker corners.

Unknowns: ``T_cam_map`` of every camera (frame) and ``T_map_m`` of every
marker except the root, whose pose fixes the frame (the gauge).  A rotation
is stored as ``R = exp(φ) · R0`` around its initial value ``R0``, with
``φ`` the 3-vector optimised (so it stays small and away from the
singularity of rotation vectors).  Corner ``k`` of marker ``m`` seen by
camera ``c``::

    X_map = R_m X_k + t_m,   X_cam = R_c X_map + t_c,   r = f ⊙ (π(X_cam) − x_obs)

with ``π`` the pinhole projection and ``x_obs`` the *undistorted* normalised
corner, so residuals are in pixels.  The Jacobian is analytic and sparse (one
8 × 12 block per sighting; ``∂(exp(φ)R0 y)/∂φ = −[R y]× J_l(φ)`` with
``J_l`` the left Jacobian of SO(3)), and :func:`scipy.optimize.least_squares`
solves with its trust-region reflective method and LSMR, under a robust
loss (soft-L1, bending at 0.5 px by default) so that a bad corner or a wrong
detection cannot pull the whole map.  The corners of a good sighting fit to a
few tenths of a pixel; a loss that bends only at 2 px lets a sighting 1 px off
(a far marker's biased corners, repeated by a robot standing still) pull with
full weight, and a whole wall turns with it.  A start many pixels off (a drifted
loop) needs a wide loss first: :func:`.mapper.build_marker_map` runs a first
pass at 30 px.  ``jacobian="2-point"`` uses finite differences
with the same ``jac_sparsity`` pattern instead (slower; for checking).

Optional priors for worlds known to look like that, as extra residuals
(``up`` is the map's vertical, ``h0`` the root marker's height):

* ``common_height``: ``(up · t_m − h0) / σ_h`` — all markers at one height;
* ``vertical``: ``(up · R_m e_z, up · R_m e_x) / σ_v`` — markers on vertical
  walls, upright (their normal and their x axis horizontal);
* ``planes``: ``(R_m e_z − n) / σ_p`` and ``(n · t_m − d) / σ_p`` — markers
  stuck on a known (or fitted, :mod:`.walls`) wall plane ``n · p = d``;
* ``distances``: ``(|C_b − C_a| − d) / σ`` — how far the camera centre
  ``C = −R_cᵀ t_c`` moved between two frames (odometry);
* ``relative_poses``: the whole relative pose of two cameras (the robot's
  motion from lidar or wheel odometry), :mod:`.relpose`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix
from scipy.spatial.transform import Rotation

from ..aruco import marker_object_points
from ..core.errors import MarkerError
from ..core.geometry import invert_transform
from .lie import left_jacobian
from .lie import skew as _skew
from .observe import Observations
from .priors import PriorTerms


@dataclass(frozen=True)
class BundleConfig:
    """Settings of :func:`bundle_adjust`.

    Attributes
    ----------
    loss : str — ``least_squares`` loss ("soft_l1", "huber", "cauchy", "linear")
    f_scale : float, pixels — where the robust loss starts to bend (scipy's Huber stalls
        from a start a few pixels off; soft-L1 does not); a few times the corner noise
    max_nfev : int — function evaluations allowed
    jacobian : str — "analytic" or "2-point" (finite differences with ``jac_sparsity``)
    common_height : bool — prior: all markers at the root marker's height
    vertical : bool — prior: markers upright on vertical walls
    up : (3,) float — the vertical in the frame optimised in (the root marker's); default its y axis
        (:data:`~.markermap.WALL_UP`: a marker upright on a wall).  :func:`.mapper.build_marker_map`
        turns its result so that this axis becomes the z of :data:`~.markermap.MARKER_MAP_FRAME`
    sigma_height : float, metres — strength of the height prior
    sigma_vertical : float, radians — strength of the vertical prior
    ftol, xtol : float — ``least_squares`` tolerances
    lsmr_maxiter : int — LSMR iterations per trust-region step (the cost per step)
    planes : tuple of (normal (3,), offset, ids) — walls: the markers ``ids`` lie in the
        plane ``normal · p = offset`` (the root marker's frame, metres) facing ``normal``
        (see :func:`.walls.fit_walls`)
    sigma_plane : float — strength of the wall prior (metres; radians for the normal)
    distances : tuple of (frame_a, frame_b, metres, sigma) — prior on the distance between
        two camera centres (e.g. from wheel odometry: scale along a drive that never
        closes its loop of co-visible markers); frames are indices of the observations
    relative_poses : tuple of (frame_a, frame_b, T_ab (4, 4), sigma (6,) or W (6, 6)) — measured
        motion of the camera from frame a to frame b (optical frame b in optical frame a) with
        standard deviations (rotation vector, radians; translation, metres) or a square-root
        information matrix ``W`` (not a covariance), see :mod:`.relpose` for the frames
    motion_scale_sigma : float — the translations of ``relative_poses`` are measured up to one
        common scale ``s`` (a wheel radius a little off, a lidar trajectory a little stretched),
        optimised with the prior ``(s − 1) / motion_scale_sigma``: the markers' known size sets
        the metric scale.  0 holds ``s = 1``
    """

    loss: str = "soft_l1"
    f_scale: float = 0.5
    max_nfev: int = 100
    jacobian: str = "analytic"
    common_height: bool = False
    vertical: bool = False
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    sigma_height: float = 0.002
    sigma_vertical: float = 0.002
    ftol: float = 1e-4
    xtol: float = 1e-8
    lsmr_maxiter: int = 100
    planes: tuple = ()
    sigma_plane: float = 0.002
    distances: tuple = ()
    relative_poses: tuple = ()
    motion_scale_sigma: float = 0.005


@dataclass
class BundleResult:
    """Optimised poses.

    :func:`bundle_adjust` returns them in the frame of its start (the root marker's, for
    :func:`.mapper.build_marker_map`); :attr:`.mapper.MapperResult.bundle` holds them turned
    into the z-up :data:`~.markermap.MARKER_MAP_FRAME`, as its map.

    Attributes
    ----------
    marker_ids : (K,) int
    T_map_m : (K, 4, 4) float — marker frame → map
    frames : (C,) int — frame index of each optimised camera
    T_map_cam : (C, 4, 4) float — optical frame → map
    residuals : (M, 4, 2) float, pixels — final corner residual of every sighting used
    rms_initial, rms_final : float, pixels — corner RMS before and after
    nfev : int
    seconds : float
    n_params, n_residuals : int
    status : str — the solver's message
    info : dict — ``sightings`` (ids) and ``frames_of_sightings`` of the residuals' rows;
        ``motion_scale``: the scale ``s`` of the measured motions (1 without them, or when held)
    """

    marker_ids: np.ndarray
    T_map_m: np.ndarray
    frames: np.ndarray
    T_map_cam: np.ndarray
    residuals: np.ndarray
    rms_initial: float
    rms_final: float
    nfev: int
    seconds: float
    n_params: int
    n_residuals: int
    status: str = ""
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class _Start:
    """The unknowns of one bundle adjustment at their initial values.

    Attributes
    ----------
    cam_frames : (C,) int — frame index of each camera optimised
    T_cam_map : (C, 4, 4) float — their initial poses (map → optical frame)
    marker_ids : (K,) int — the markers optimised
    T_map_m : (K, 4, 4) float — their initial poses
    root : int — id of the marker held fixed
    """

    cam_frames: np.ndarray
    T_cam_map: np.ndarray
    marker_ids: np.ndarray
    T_map_m: np.ndarray
    root: int


class _Problem(PriorTerms):
    def __init__(self, obs: Observations, start: _Start, opts: BundleConfig):
        cam_frames, T_cam_map0, marker_ids = start.cam_frames, start.T_cam_map, start.marker_ids
        T_map_m0, root = start.T_map_m, start.root
        self.opts = opts
        self.C = len(cam_frames)
        self.ids = np.asarray(marker_ids)
        self.K = len(self.ids)
        node = {int(i): k for k, i in enumerate(self.ids)}
        cam_of = -np.ones(obs.n_frames, int)
        cam_of[cam_frames] = np.arange(self.C)
        self.cam_of = cam_of
        use = np.isin(obs.ids, self.ids) & (cam_of[obs.frame] >= 0)
        self.use = np.flatnonzero(use)
        self.sc = cam_of[obs.frame[self.use]]
        self.sm = np.array([node[int(i)] for i in obs.ids[self.use]], dtype=int)
        self.x_obs = obs.normalized()[self.use]  # (S, 4, 2)
        self.f = np.array([obs.camera.K[0, 0], obs.camera.K[1, 1]])
        self.X = marker_object_points(obs.size)  # (4, 3)
        self.root = node[int(root)]
        self.free = np.array([k for k in range(self.K) if k != self.root], dtype=int)
        self.mcol = -np.ones(self.K, int)
        self.mcol[self.free] = 6 * self.C + 6 * np.arange(len(self.free))
        self.Rc0 = T_cam_map0[:, :3, :3].copy()
        self.Rm0 = T_map_m0[:, :3, :3].copy()
        self.x0 = np.concatenate(
            [
                np.column_stack([np.zeros((self.C, 3)), T_cam_map0[:, :3, 3]]).ravel(),
                np.column_stack([np.zeros((len(self.free), 3)), T_map_m0[self.free, :3, 3]]).ravel(),
            ]
        )
        self.t_root = T_map_m0[self.root, :3, 3].copy()
        self.up = np.asarray(opts.up, float) / np.linalg.norm(opts.up)
        self.h0 = float(self.up @ self.t_root)
        # wall planes: normal n0 turned by θ about ``up``, offset d — both optimised
        self.n0 = np.array([np.asarray(pl[0], float) / np.linalg.norm(pl[0]) for pl in opts.planes]).reshape(
            -1, 3
        )
        self.pcol0 = 6 * self.C + 6 * len(self.free)
        self.x0 = np.concatenate(
            [self.x0, np.column_stack([np.zeros(len(self.n0)), [pl[1] for pl in opts.planes]]).ravel()]
        )
        # one scale of the measured motions (relpose), the last unknown, when it is free
        self.scol = len(self.x0) if opts.relative_poses and opts.motion_scale_sigma > 0 else -1
        if self.scol >= 0:
            self.x0 = np.append(self.x0, 1.0)
        self._pattern()

    # ---- parameters -> poses
    def unpack(self, x):
        pc = x[: 6 * self.C].reshape(self.C, 6)
        pm = x[6 * self.C : self.pcol0].reshape(-1, 6)
        Rc = Rotation.from_rotvec(pc[:, :3]).as_matrix() @ self.Rc0
        Rm = self.Rm0.copy()
        tm = np.zeros((self.K, 3))
        tm[self.root] = self.t_root
        phim = np.zeros((self.K, 3))
        if len(self.free):
            Rm[self.free] = Rotation.from_rotvec(pm[:, :3]).as_matrix() @ self.Rm0[self.free]
            tm[self.free] = pm[:, 3:]
            phim[self.free] = pm[:, :3]
        return pc[:, :3], Rc, pc[:, 3:], phim, Rm, tm

    def _pattern(self):
        S = len(self.use)
        rows = np.arange(8 * S).reshape(S, 4, 2, 1)
        cc = 6 * self.sc[:, None] + np.arange(6)
        mc = self.mcol[self.sm][:, None] + np.arange(6)
        cols = np.concatenate([cc, mc], 1)[:, None, None, :]  # (S, 1, 1, 12)
        r = np.broadcast_to(rows, (S, 4, 2, 12))
        c = np.broadcast_to(cols, (S, 4, 2, 12))
        self.valid = np.broadcast_to((c >= 0), (S, 4, 2, 12)) & (
            np.broadcast_to(np.arange(12) < 6, (S, 4, 2, 12)) | (self.mcol[self.sm] >= 0)[:, None, None, None]
        )
        self.rows, self.cols = r[self.valid], c[self.valid]
        row = self._prior_pattern(8 * S)
        self.n_res = row
        self.n_par = len(self.x0)

    def sparsity(self):
        r = np.concatenate([self.rows, self.prow])
        c = np.concatenate([self.cols, self.pcol])
        return coo_matrix((np.ones(len(r)), (r, c)), shape=(self.n_res, self.n_par)).tocsr()

    def _points(self, x):
        phic, Rc, tc, phim, Rm, tm = self.unpack(x)
        RmX = np.einsum("sij,kj->ski", Rm[self.sm], self.X)  # (S, 4, 3)
        Xw = RmX + tm[self.sm][:, None]
        RcXw = np.einsum("sij,skj->ski", Rc[self.sc], Xw)
        Xc = RcXw + tc[self.sc][:, None]
        return phic, Rc, phim, Rm, tm, RmX, RcXw, Xc

    def residuals(self, x):
        _, _, _, Rm, tm, _, _, Xc = self._points(x)
        uv = Xc[..., :2] / Xc[..., 2:3]
        r = ((uv - self.x_obs) * self.f).ravel()
        return np.concatenate([r, self._prior_res(Rm, tm, x)])

    def jacobian(self, x):
        phic, Rc, phim, Rm, tm, RmX, RcXw, Xc = self._points(x)
        S = len(self.use)
        z = Xc[..., 2]
        P = np.zeros((S, 4, 2, 3))
        P[..., 0, 0] = self.f[0] / z
        P[..., 1, 1] = self.f[1] / z
        P[..., 0, 2] = -self.f[0] * Xc[..., 0] / z**2
        P[..., 1, 2] = -self.f[1] * Xc[..., 1] / z**2
        Jlc = left_jacobian(phic)[self.sc]  # (S, 3, 3)
        Jlm = left_jacobian(phim)[self.sm]
        d_phic = -_skew(RcXw) @ Jlc[:, None]  # (S, 4, 3, 3)
        Rcs = Rc[self.sc][:, None]  # (S, 1, 3, 3)
        d_phim = Rcs @ (-_skew(RmX) @ Jlm[:, None])
        blocks = np.concatenate(
            [P @ d_phic, P, P @ d_phim, P @ np.broadcast_to(Rcs, (S, 4, 3, 3))], axis=-1
        )  # (S, 4, 2, 12)
        vals = [blocks[self.valid]]
        vals += self._prior_jac(x, phic, Rc, phim, Rm, tm)
        v = np.concatenate([np.ravel(a) for a in vals])
        r = np.concatenate([self.rows, self.prow])
        c = np.concatenate([self.cols, self.pcol])
        return coo_matrix((v, (r, c)), shape=(self.n_res, self.n_par)).tocsr()


def bundle_adjust(
    obs: Observations,
    T_map_m0: dict[int, np.ndarray],
    T_map_cam0: dict[int, np.ndarray],
    root: int,
    options: BundleConfig | None = None,
) -> BundleResult:
    """Jointly optimise marker and camera poses (see the module docstring).

    Parameters
    ----------
    obs : Observations — corners of every sighting
    T_map_m0 : dict id → (4, 4) — initial marker poses (their ids are the markers optimised)
    T_map_cam0 : dict frame index → (4, 4) — initial camera poses (the frames optimised)
    root : int — marker held fixed (must be in ``T_map_m0``)
    options : BundleConfig — loss, tolerances, priors (default ``BundleConfig()``)
    """
    opts = options or BundleConfig()
    if root not in T_map_m0:
        raise MarkerError(f"bundle_adjust: root marker {root} has no initial pose")
    ids = np.array(sorted(T_map_m0), dtype=int)
    frames = np.array(sorted(T_map_cam0), dtype=int)
    if len(frames) == 0:
        raise MarkerError(f"{obs.source}: no camera pose to optimise")
    Tm = np.array([T_map_m0[int(i)] for i in ids])
    Tc = np.array([invert_transform(T_map_cam0[int(f)]) for f in frames])
    prob = _Problem(obs, _Start(frames, Tc, ids, Tm, root), opts)
    t0 = time.perf_counter()
    r0 = prob.residuals(prob.x0)[: 8 * len(prob.use)]
    kw = dict(loss=opts.loss, f_scale=opts.f_scale, max_nfev=opts.max_nfev, x_scale="jac",
              ftol=opts.ftol, xtol=opts.xtol, method="trf", tr_solver="lsmr",
              tr_options={"maxiter": opts.lsmr_maxiter})  # fmt: skip
    if opts.jacobian == "analytic":
        sol = least_squares(prob.residuals, prob.x0, jac=prob.jacobian, **kw)
    elif opts.jacobian == "2-point":
        sol = least_squares(prob.residuals, prob.x0, jac="2-point", jac_sparsity=prob.sparsity(), **kw)
    else:
        raise MarkerError(f"unknown jacobian {opts.jacobian!r}; use 'analytic' or '2-point'")
    secs = time.perf_counter() - t0
    _, Rc, tc, _, Rm, tm = prob.unpack(sol.x)
    T_cam_map = np.tile(np.eye(4), (prob.C, 1, 1))
    T_cam_map[:, :3, :3], T_cam_map[:, :3, 3] = Rc, tc
    T_map_m = np.tile(np.eye(4), (prob.K, 1, 1))
    T_map_m[:, :3, :3], T_map_m[:, :3, 3] = Rm, tm
    res = prob.residuals(sol.x)[: 8 * len(prob.use)]
    return BundleResult(
        ids, T_map_m, frames, invert_transform(T_cam_map), res.reshape(-1, 4, 2),
        float(np.sqrt(np.mean(r0**2) * 2)), float(np.sqrt(np.mean(res**2) * 2)),
        int(sol.nfev), secs, prob.n_par, prob.n_res, str(sol.message),
        {"sightings": obs.ids[prob.use], "frames_of_sightings": obs.frame[prob.use],
         "motion_scale": float(sol.x[prob.scol]) if prob.scol >= 0 else 1.0},
    )  # fmt: skip
