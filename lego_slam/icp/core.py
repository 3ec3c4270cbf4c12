"""Production 2D ICP: KD-tree correspondences, one-to-one filtering, rejection, PL-ICP, robust weights.

:func:`icp` moves a ``source`` point set (the new scan Sₙ) onto a ``target``
(the previous scan Sₙ₋₁ or a local map) and returns an
:class:`~lego_slam.icp.config.ICPResult` whose ``T`` maps source points into
the target frame.  The target's KD-tree (and its normals, for point-to-line)
is built once, in :class:`ICPTarget`, and may be reused across calls.

Each iteration of :func:`_iterate`

1. moves the source by the current estimate,
2. finds each moved point's nearest target point (:func:`_match`: ``cKDTree``, or
   for point-to-line the compiled KD-tree of :mod:`lego_slam.icp.compiled` where numba
   is installed, which gives the same pairs; rejecting pairs longer than
   ``max_distance``), optionally keeps pairs one-to-one (``unique`` or ``mutual``)
   and only the best ``trim_fraction``,
3. weighs residuals with a robust kernel (:func:`_weights`: Huber, Cauchy),
4. solves for the update (:mod:`lego_slam.icp.steps`): closed-form weighted
   Procrustes for point-to-point, the linearised 3×3 normal equations of the
   point-to-line distance ``nᵀ(R p + t − q)`` for PL-ICP (Censi 2008),
5. stops when the update is smaller than ``eps_translation``/``eps_rotation``.

Plain configurations (``correspondence="nn"``, or ``"unique"`` with ``compiled_unique`` where
numba is installed; no trimming, no robust kernel, no ``eps_error``) without ``history`` run the same
iterations in
:func:`_iterate_plain`: one call per iteration pairs the moved source with
the target and sums the pairs up (:class:`_ArrayPairs`: an incremental
``cKDTree`` search and a Gram matrix with numpy; :class:`lego_slam.icp.compiled.CompiledPairs`: a
compiled KD-tree where numba is installed), and the step is solved from those
sums in closed form.  Both give the general loop's transforms up to rounding.

With ``coarse_stride > 1`` the loop runs twice: first on every
``coarse_stride``-th source point to a looser tolerance, then on all points.
A last pass at the final estimate (:func:`_result`) gives the RMSE, inlier
fraction, covariance (residual variance × inverse Gauss–Newton Hessian) and
the degeneracy test: the eigenvalue ratio of the point-to-line constraint
Hessian, which collapses when the scene leaves a direction unconstrained (a
featureless corridor).  With ``degeneracy_remap`` (point-to-line) every step
already leaves such directions out (:func:`~lego_slam.icp.steps.remap_degenerate`),
so the result keeps the initial guess, or the prior, along them.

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

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ..core import geometry as geo
from ..core.errors import RegistrationError
from .config import ICPConfig, ICPResult, IterationState
from .scan import normals_from_beams, normals_pca
from .steps import (
    eig3_sym,
    inv3_sym,
    p2l_step,
    p2l_step_gram,
    p2l_system,
    p2l_system_gram,
    p2p_hessian,
    p2p_step,
    p2p_step_sums,
)

__all__ = ["ICPTarget", "as_transform", "icp"]


# --------------------------------------------------------------------------- the target
class ICPTarget:
    """A target point set prepared for repeated registration: its KD-tree and normals.

    Parameters
    ----------
    points : (M, 2) float
        Target points (metres, target frame).
    normals : (M, 2) float, optional
        Unit normals; computed on first use when not given.
    normal_ok : (M,) bool, optional
        Which normals are usable (default: all given ones).
    ordered : bool
        The points are in beam order (one scan): normals from neighbouring
        beams instead of a PCA over KD-tree neighbours.
    viewpoint : (2,) float or None
        Sensor position the normals face (only their line matters for PL-ICP).
    """

    def __init__(
        self,
        points: ArrayLike,
        *,
        normals: ArrayLike | None = None,
        normal_ok: ArrayLike | None = None,
        ordered: bool = False,
        viewpoint: ArrayLike | None = None,
    ) -> None:
        self.points = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        self._tree: cKDTree | None = None  # built on first use (tree)
        self.ordered = ordered
        self.viewpoint = viewpoint
        self._normals: np.ndarray | None = None
        self._normal_ok: np.ndarray | None = None
        self._all_ok: bool | None = None
        # lookups of the fast loop (tables())
        self._points_ext: np.ndarray | None = None
        self._matched_ext: np.ndarray | None = None
        self._lines: np.ndarray | None = None
        self._line_ok: np.ndarray | None = None
        self._kd: tuple | None = None  # the compiled loop's tree (compiled_tree())
        self._kd_lines: tuple | None = None  # its lines (compiled_lines())
        self._kd_args: tuple | None = None  # compiled_pairs()' arguments (its one-to-one scratch all −1)
        if normals is not None:
            self._normals = np.asarray(normals, dtype=float).reshape(-1, 2)
            if len(self._normals) != len(self.points):
                raise ValueError(f"{len(self._normals)} normals for {len(self.points)} target points")
            self._normal_ok = (
                np.ones(len(self.points), bool) if normal_ok is None else np.asarray(normal_ok, bool)
            )

    def __len__(self) -> int:
        return len(self.points)

    @property
    def tree(self) -> cKDTree:
        """The points' KD-tree (``scipy.spatial.cKDTree``), built on first use."""
        if self._tree is None:
            self._tree = cKDTree(self.points, balanced_tree=False, compact_nodes=False)
        return self._tree

    def tables(self, cfg: ICPConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Row lookups of the plain loop, each with a last row ``M`` for "no match" (cached).

        Returns
        -------
        points : (M + 1, 2) float
            The target points; row ``M`` lies at infinity.
        usable : (M + 1,) bool
            A match on this row counts (point-to-line: its normal is usable); row ``M`` never does.
        lines : (M + 1, 3) float or None
            Point-to-line: :meth:`lines`; None for point-to-point.
        """
        if self._points_ext is None:
            self._points_ext = np.vstack([self.points, np.full((1, 2), np.inf)])
            self._matched_ext = np.append(np.ones(len(self.points), bool), False)
        if cfg.method != "p2l":
            return self._points_ext, self._matched_ext, None
        lines, ok = self.lines(cfg)
        return self._points_ext, ok, lines

    def compiled_tree(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The compiled loop's KD-tree (built once): ``(points in tree order, nodes, split, order)``."""
        if self._kd is None:
            from .compiled import kd_build  # numba: slow to import, only the plain loop's pairs need it

            order, nodes, split = kd_build(np.ascontiguousarray(self.points))
            self._kd = (np.ascontiguousarray(self.points[order]), nodes, split, order)
        return self._kd

    def compiled_pairs(self, moved: np.ndarray, cfg: ICPConfig) -> tuple[int, np.ndarray, np.ndarray]:
        """``(candidates, si, di)`` of ``cfg.correspondence`` ``"nn"`` or ``"unique"`` pairs of ``moved (N, 2)``
        inside ``cfg.max_distance`` whose target normal is usable (point-to-line), from the compiled tree
        (:func:`lego_slam.icp.compiled.kd_match`)."""
        from .compiled import kd_match  # numba: slow to import, only the compiled pairs need it

        if self._kd_args is None:
            tp, nodes, split, order = self.compiled_tree()
            owner = np.full(len(self.points), -1, np.int64)
            self._kd_args = ((tp, nodes, split), (self.compiled_lines(cfg)[1], order), owner, owner[:0])
        tree, lines, owner, none = self._kd_args
        gate2 = cfg.max_distance * cfg.max_distance
        owner = owner if cfg.correspondence == "unique" else none
        return kd_match(np.ascontiguousarray(moved), tree, lines, gate2, owner)

    def compiled_lines(self, cfg: ICPConfig) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`lines` in the compiled tree's order, without the "no match" row (cached)."""
        if self._kd_lines is None:
            normals, ok = self.normals(cfg.normal_k, cfg.normal_radius, cfg.normal_flatness)
            tp, _, _, order = self.compiled_tree()
            from .compiled import kd_lines  # numba: slow to import, only the plain loop's pairs need it

            self._kd_lines = kd_lines(tp, normals, np.asarray(ok, np.bool_), order)
        return self._kd_lines

    def lines(self, cfg: ICPConfig) -> tuple[np.ndarray, np.ndarray]:
        """``(lines (M + 1, 3), ok (M + 1,))``: ``[nₓ, n_y, nᵀq]`` of each target line, zero where the
        normal is not usable (``ok`` False there and on the last row, which stands for "no match")."""
        if self._lines is None:
            normals, ok = self.normals(cfg.normal_k, cfg.normal_radius, cfg.normal_flatness)
            ok = np.append(np.asarray(ok, bool), False)
            lines = np.zeros((len(self.points) + 1, 3))
            lines[:-1, :2] = normals
            lines[:-1, 2] = np.einsum("ij,ij->i", normals, self.points)
            lines[~ok] = 0.0
            self._lines, self._line_ok = lines, ok
        return self._lines, self._line_ok

    @property
    def all_normals_ok(self) -> bool:
        """Every normal is usable (set once the normals exist)."""
        if self._normal_ok is None:
            return False
        if self._all_ok is None:
            self._all_ok = bool(self._normal_ok.all())
        return self._all_ok

    def normals_for(self, cfg: ICPConfig) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The normals point-to-line ICP with ``cfg`` needs (``(None, None)`` for point-to-point)."""
        if cfg.method != "p2l":
            return None, None
        return self.normals(cfg.normal_k, cfg.normal_radius, cfg.normal_flatness)

    def normals(
        self, k: int = 7, radius: float = 0.5, flatness: float = 0.3
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(normals (M, 2), ok (M,))``, computed once (with the first arguments given) and cached."""
        if self._normals is None:
            if len(self.points) < 3:
                self._normals, self._normal_ok = (
                    np.zeros((len(self.points), 2)),
                    np.zeros(len(self.points), bool),
                )
            elif self.ordered:
                self._normals, self._normal_ok = normals_from_beams(
                    self.points,
                    window=max(1, (k - 1) // 2),
                    max_gap=radius,
                    viewpoint=self.viewpoint,
                    max_flatness=flatness,
                )
            else:
                self._normals, self._normal_ok = normals_pca(
                    self.points,
                    k,
                    radius=radius,
                    tree=self.tree,
                    viewpoint=self.viewpoint,
                    max_flatness=flatness,
                )
        return self._normals, self._normal_ok


def as_transform(init: ArrayLike | None) -> np.ndarray:
    """An initial guess as a 3×3 SE(2) matrix: ``None`` (identity), a pose ``[x, y, yaw]`` or a 3×3."""
    if init is None:
        return np.eye(3)
    a = np.asarray(init, dtype=float)
    if a.shape == (3,):
        return geo.se2_to_matrix(a)
    if a.shape == (3, 3):
        return a.copy()
    raise ValueError(f"init must be None, a pose (3,) or a 3x3 matrix, got shape {a.shape}")


# --------------------------------------------------------------------------- one iteration's parts
@dataclass
class _Matches:
    """Correspondences of the moved source points, after rejection.

    ``src[k]`` (a source row) is paired with ``dst[k]`` (a target row);
    ``points`` are those moved source points and ``partners`` their target
    normals (point-to-line) or target points (point-to-point).
    """

    src: np.ndarray  # (K,) int
    dst: np.ndarray  # (K,) int
    residual: np.ndarray  # (K,) float, metres: point distances (p2p) or distances to the lines (p2l)
    n_candidates: int  # pairs inside max_distance before one-to-one filtering and trimming
    points: np.ndarray  # (K, 2) float
    partners: np.ndarray  # (K, 2) float


def _match(moved: np.ndarray, target: ICPTarget, cfg: ICPConfig, normals, normal_ok) -> _Matches:
    """Correspondences of moved source points (``normals`` None for point-to-point).

    Point-to-line nearest-neighbour and one-to-one pairs come from the compiled
    KD-tree where numba is installed (:meth:`ICPTarget.compiled_pairs`: the same
    pairs as the ``cKDTree`` search and its stable sort by distance); the residuals
    and the step are computed from them as for any other pairs.
    """
    compiled = normals is not None and cfg.correspondence in ("nn", "unique") and _compiled_available()
    if compiled:  # the pairs with an unusable normal are dropped already
        n_candidates, si, di = target.compiled_pairs(moved, cfg)
        dd = None
    else:
        si, di, dd, n_candidates = _match_kdtree(moved, target, cfg)
    if normals is not None:
        if not compiled and not target.all_normals_ok:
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
    return _Matches(si, di, r, n_candidates, p, n)


@functools.cache
def _compiled_available() -> bool:
    """numba is installed (:mod:`lego_slam.icp.compiled` is imported on the first ask, the answer kept)."""
    from . import compiled  # numba: slow to import, only the compiled pairs need it

    return compiled.numba is not None


def _match_kdtree(moved: np.ndarray, target: ICPTarget, cfg: ICPConfig):
    """``(si, di, distances, candidates)``: the pairs of :func:`_match` from the target's ``cKDTree``."""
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
    return si, di, dd, n_candidates


def _weights(r: np.ndarray, cfg: ICPConfig) -> np.ndarray:
    """Robust weights ``(K,)`` of residuals ``r`` (all 1 without a kernel)."""
    if cfg.robust == "none":
        return np.ones(len(r))
    a = np.abs(r) / cfg.robust_scale
    if cfg.robust == "huber":
        return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-300))
    return 1.0 / (1.0 + a * a)  # cauchy


class _Nearest:
    """The nearest target point of each moving source point, searched again only where it may have changed.

    A search at positions ``x`` finds each point's nearest target point
    (distance ``d₁``) and its second nearest (``d₂``).  By the triangle
    inequality, a point that has since moved by less than ``(d₂ − d₁) / 2``
    still has the same nearest target point, so only the others are searched
    again: the answer is exactly the KD-tree's.  The search radius is twice
    the gate; a point with no target point inside it keeps none while it
    moves less than the gate.

    Parameters
    ----------
    tree : cKDTree
        The target's tree.
    points : (M + 1, 2) float
        Target points with a last row at infinity (:meth:`ICPTarget.tables`).
    gate : float
        ``max_distance``, metres (may be infinite).
    """

    def __init__(self, tree: cKDTree, points: np.ndarray, gate: float) -> None:
        self.tree, self.points, self.gate = tree, points, gate
        self.none = len(points) - 1
        self.radius = 2.0 * gate
        self.ref: np.ndarray | None = None  # (N, 2) positions of the last search
        self.j: np.ndarray | None = None  # (N,) nearest target row there (none: ``M``)
        self.slack2: np.ndarray | None = None  # (N,) squared move that keeps it

    def _search(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d, j = self.tree.query(x, k=2, distance_upper_bound=self.radius)
        d1 = np.minimum(d[:, 0], self.radius)
        slack = 0.5 * (np.minimum(d[:, 1], self.radius) - d1)
        j1 = j[:, 0]
        if math.isfinite(self.gate):
            slack[j1 == self.none] = self.radius - self.gate
        slack -= 1e-9  # a margin for rounding, metres
        np.maximum(slack, 0.0, out=slack)
        return j1, slack * slack

    def __call__(self, moved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(rows (N,), points (N, 2))``: each moved point's nearest target row within the gate
        (``M`` for none) and the point on that row (at infinity for none)."""
        if self.ref is not None:
            e = moved - self.ref
            e *= e
            redo = np.flatnonzero(e[:, 0] + e[:, 1] >= self.slack2)
            if 2 * len(redo) <= len(moved):
                if len(redo):
                    x = moved.take(redo, axis=0)
                    self.ref[redo] = x
                    self.j[redo], self.slack2[redo] = self._search(x)
                return self._gated(moved)
        self.ref = moved.copy()
        self.j, self.slack2 = self._search(moved)
        return self._gated(moved)

    def _gated(self, moved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self.points.take(self.j, axis=0)
        e = moved - q
        e *= e
        inside = e[:, 0] + e[:, 1] < self.gate * self.gate
        return np.where(inside, self.j, self.none), q


class _ArrayPairs:
    """The pairs of the plain loop and their sums, with numpy and the target's KD-tree (:class:`_Nearest`)."""

    def __init__(self, target: ICPTarget, src: np.ndarray, cfg: ICPConfig) -> None:
        self.src = np.column_stack([src, np.ones(len(src))])  # (N, 3) homogeneous
        self.points, self.usable, self.lines = target.tables(cfg)
        self.nearest = _Nearest(target.tree, self.points, cfg.max_distance)
        self.ones = np.ones(len(src))
        self.rows = np.ones((len(src), 7))
        self.line_rows = target.lines(cfg)[0]  # the final pass's lines, whatever the metric

    def pairs(self, c: float, s: float, x: float, y: float) -> tuple[np.ndarray | None, np.ndarray, list]:
        """``(src rows or None for all, target rows, G)`` at the pose ``R = [[c, −s], [s, c]], t = (x, y)``.

        ``G`` is the Gram matrix (upper triangle used) of the pairs' rows
        ``[1, pₓ, p_y, qₓ, q_y]`` (point-to-point) or
        ``[1, pₓ, p_y, nₓ, n_y, n × p, r]`` (point-to-line, :func:`_line_gram`).
        """
        moved = self.src @ np.array([[c, s], [-s, c], [x, y]])
        j, q = self.nearest(moved)
        ok = self.usable.take(j)
        if ok.all():
            si, di, p = None, j, moved
        else:
            si = np.flatnonzero(ok)
            di, p, q = j.take(si), moved.take(si, axis=0), q.take(si, axis=0)
        k = len(di)
        if self.lines is not None:
            return si, di, _line_gram(p, self.lines.take(di, axis=0), self.rows)
        (sp0, sp1), (sq0, sq1) = (self.ones[:k] @ p).tolist(), (self.ones[:k] @ q).tolist()
        (xx, xy), (yx, yy) = (p.T @ q).tolist()
        return si, di, [[k, sp0, sp1, sq0, sq1], [0.0, 0.0, 0.0, xx, xy], [0.0, 0.0, 0.0, yx, yy]]

    def final(self, pose: tuple[float, float, float, float], matches) -> tuple[int, list, float]:
        """The final pass's sums: ``(pairs, G, Σ‖p − q‖²)`` at ``pose = (c, s, x, y)``.

        ``matches`` are the ``(src rows, target rows)`` to evaluate (None: pair
        again); ``G`` is the Gram matrix of their point-to-line rows
        (:func:`_line_gram`; zero normals where unusable, whatever the metric).
        """
        c, s, x, y = pose
        if matches is None:
            si, di, _ = self.pairs(c, s, x, y)
            si = np.arange(len(self.src)) if si is None else si
        else:
            si, di = matches
        p = self.src[si, :2] @ np.array([[c, s], [-s, c]]) + (x, y)
        if len(si) == 0:
            return 0, [], 0.0
        G = _line_gram(p, self.line_rows.take(di, axis=0), np.ones((len(si), 7)))
        d = p - self.points.take(di, axis=0)
        d *= d
        return len(si), G, float(d.sum())


# --------------------------------------------------------------------------- the loop
@dataclass
class _Estimate:
    """The loop's state: the source pose ``(x, y, yaw)`` in the target frame and how the loop went."""

    x: float
    y: float
    yaw: float
    iterations: int = 0
    converged: bool = False
    reason: str = ""  # why the loop stopped early, if it did
    matches: tuple[np.ndarray, np.ndarray] | None = None  # (src, dst) rows of the last iteration
    step: tuple[float, float] = (math.inf, math.inf)  # the last update: centroid shift (m), rotation (rad)
    nearest: object | None = None  # the plain loop's pair finder, reused by the final pass

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> _Estimate:
        return cls(float(T[0, 2]), float(T[1, 2]), math.atan2(T[1, 0], T[0, 0]))

    def matrix(self) -> np.ndarray:
        """The estimate as a 3×3 SE(2) matrix."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        T = np.eye(3)
        T[:2, :2], T[:2, 2] = [[c, -s], [s, c]], (self.x, self.y)
        return T

    def move(self, points: np.ndarray) -> np.ndarray:
        """Source points ``(N, 2)`` moved into the target frame by the estimate."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        moved = points @ np.array([[c, s], [-s, c]])
        moved += (self.x, self.y)
        return moved

    def update(self, theta: float, t: np.ndarray) -> None:
        """Apply an update ``(R(theta), t)`` on the left: the new estimate is ``update ∘ estimate``."""
        cs, sn = math.cos(theta), math.sin(theta)
        self.x, self.y = cs * self.x - sn * self.y + float(t[0]), sn * self.x + cs * self.y + float(t[1])
        self.yaw += theta


@dataclass(frozen=True)
class _Stage:
    """One run of the loop: which source points, how tight, how long."""

    points: np.ndarray  # (N, 2) source points of this stage
    stride: int  # their row step in the whole source (for the history's indices)
    eps_translation: float  # metres
    eps_rotation: float  # radians
    max_iterations: int
    prior: tuple[np.ndarray, np.ndarray] | None  # (pose (3,), information (3, 3)) or None


def _iterate(stage: _Stage, target: ICPTarget, cfg: ICPConfig, est: _Estimate, history: list | None) -> None:
    """Run ICP iterations of one stage, updating ``est`` in place."""
    if history is None and _plain(cfg):
        _iterate_plain(stage, target, cfg, est)
        return
    normals, normal_ok = target.normals_for(cfg)
    prev_rmse = np.inf
    for _ in range(stage.max_iterations):
        m = _match(est.move(stage.points), target, cfg, normals, normal_ok)
        if len(m.src) < cfg.min_points:
            est.reason = (
                f"only {len(m.src)} correspondences within {cfg.max_distance} m (need {cfg.min_points})"
            )
            break
        est.iterations += 1
        est.matches = (m.src, m.dst)
        if history is not None or cfg.eps_error > 0:
            rmse = float(np.sqrt(np.mean(m.residual * m.residual)))
        if history is not None:
            history.append(
                IterationState(est.matrix(), m.src * stage.stride, m.dst.copy(), rmse, m.n_candidates)
            )
        w = _weights(m.residual, cfg) if cfg.robust != "none" else None
        if cfg.method == "p2p":
            theta, R, t = p2p_step(m.points, m.partners, w)
            centroid = m.points.mean(0)
            shift = math.hypot(*(R @ centroid + t - centroid))
        else:
            prior = None if stage.prior is None else (*stage.prior, (est.x, est.y, est.yaw))
            remap = cfg.degeneracy_threshold if cfg.degeneracy_remap else 0.0
            theta, t, shift = p2l_step(m.points, m.partners, m.residual, w, prior, remap)
        est.update(theta, t)
        est.step = (shift, abs(theta))
        if shift < stage.eps_translation and abs(theta) < stage.eps_rotation:
            est.converged = True
            break
        if cfg.eps_error > 0:
            if abs(prev_rmse - rmse) < cfg.eps_error:
                est.converged = True
                break
            prev_rmse = rmse


def _plain(cfg: ICPConfig) -> bool:
    """Nearest-neighbour matches (one-to-one ``"unique"`` ones too with ``compiled_unique`` where numba is
    installed), no trimming, no robust kernel, no error test: :func:`_iterate_plain` applies."""
    if cfg.trim_fraction < 1.0 or cfg.robust != "none" or cfg.eps_error > 0:
        return False
    if cfg.correspondence == "unique" and cfg.compiled_unique:
        return _compiled_available()
    return cfg.correspondence == "nn"


def _iterate_plain(stage: _Stage, target: ICPTarget, cfg: ICPConfig, est: _Estimate) -> None:
    """:func:`_iterate` for plain configurations (:func:`_plain`) without history: the same iterations.

    The pairs and their sums come from one call per iteration
    (:class:`_ArrayPairs`, or :class:`lego_slam.icp.compiled.CompiledPairs` where numba is
    installed), each step is solved from those sums
    (:func:`~lego_slam.icp.steps.p2p_step_sums`,
    :func:`~lego_slam.icp.steps.p2l_step_gram`).
    """
    pairs = _pairs_finder(target, stage.points, cfg)
    est.nearest = pairs
    remap = cfg.degeneracy_threshold if cfg.degeneracy_remap else 0.0
    p2l = cfg.method == "p2l"
    left = stage.max_iterations
    if stage.prior is None and hasattr(pairs, "iterate"):  # the whole loop in one compiled call
        from .compiled import CONVERGED, HAND_OVER, RAN_OUT  # loaded already by _pairs_finder

        pose = np.array([est.x, est.y, est.yaw])
        params = np.array([pairs.gate2, left, cfg.min_points, stage.eps_translation, stage.eps_rotation,
                           float(p2l), remap])  # fmt: skip
        (status, done, _, shift, turn), kept = pairs.iterate(pose, params)
        est.x, est.y, est.yaw = float(pose[0]), float(pose[1]), float(pose[2])
        est.iterations += int(done)
        left -= int(done)
        if kept is not None:
            est.matches = kept
            est.step = (float(shift), float(turn))
        if status == CONVERGED:
            est.converged = True
            left = 0
        elif status != HAND_OVER:  # the cap, or too few pairs: Python finds the same
            left = 0 if status == RAN_OUT else 1
    for _ in range(left):
        si, di, G = pairs.pairs(math.cos(est.yaw), math.sin(est.yaw), est.x, est.y)
        k = len(di)
        if k < cfg.min_points:
            est.reason = f"only {k} correspondences within {cfg.max_distance} m (need {cfg.min_points})"
            break
        est.iterations += 1
        est.matches = (si, di)
        if p2l:
            prior = None if stage.prior is None else (*stage.prior, (est.x, est.y, est.yaw))
            theta, tx, ty, shift = p2l_step_gram(G, prior, remap)
        else:
            sums = (G[0][1], G[0][2]), (G[0][3], G[0][4]), [[G[1][3], G[1][4]], [G[2][3], G[2][4]]]
            theta, tx, ty, shift = p2p_step_sums(k, *sums)
        est.update(theta, (tx, ty))
        est.step = (shift, abs(theta))
        if shift < stage.eps_translation and abs(theta) < stage.eps_rotation:
            est.converged = True
            break
    if est.matches is not None and est.matches[0] is None:
        est.matches = (np.arange(len(stage.points)), est.matches[1])


def _pairs_finder(target: ICPTarget, points: np.ndarray, cfg: ICPConfig):
    """The plain loop's pair finder: compiled where numba is installed, else numpy."""
    from . import compiled  # numba: slow to import, only the plain loop needs it

    if compiled.numba is not None:
        return compiled.CompiledPairs(target, points, cfg)
    return _ArrayPairs(target, points, cfg)


def _line_gram(p: np.ndarray, line: np.ndarray, rows: np.ndarray) -> list[list[float]]:
    """Gram matrix ``(7, 7)`` of the rows ``[1, pₓ, p_y, nₓ, n_y, n_y pₓ − nₓ p_y, nᵀp − nᵀq]``.

    ``p (K, 2)`` are moved source points, ``line (K, 3)`` their target lines
    (:meth:`ICPTarget.lines`), ``rows (≥ K, 7)`` a buffer whose first column is 1.
    """
    w = rows[: len(p)]
    w[:, 1:3] = p
    w[:, 3:5] = line[:, :2]
    np.multiply(line[:, 1], p[:, 0], out=w[:, 5])
    w[:, 5] -= line[:, 0] * p[:, 1]
    np.multiply(line[:, 0], p[:, 0], out=w[:, 6])
    w[:, 6] += line[:, 1] * p[:, 1]
    w[:, 6] -= line[:, 2]
    return (w.T @ w).tolist()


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
    if prior is not None:
        prior = (
            np.asarray(prior[0], dtype=float).reshape(3),
            np.asarray(prior[1], dtype=float).reshape(3, 3),
        )
    states: list[IterationState] | None = [] if history else None
    est = _Estimate.from_matrix(as_transform(init))
    iterations = 0
    remaining = cfg.max_iterations

    # stage 1 (optional): every stride-th point, to the coarse tolerance
    stride = cfg.coarse_stride
    coarse = stride > 1 and len(src) >= 4 * stride * cfg.min_points
    if coarse:
        eps_t, eps_r = max(cfg.coarse_eps, cfg.eps_translation), max(cfg.coarse_eps, cfg.eps_rotation)
        # the coarse stage sees 1/stride of the points: scale the prior with it
        coarse_prior = None if prior is None else (prior[0], prior[1] / stride)
        _iterate(
            _Stage(src[::stride], stride, eps_t, eps_r, cfg.max_iterations, coarse_prior),
            tgt,
            cfg,
            est,
            states,
        )
        iterations = est.iterations
        remaining = max(cfg.max_iterations - iterations, 1)
        if cfg.fine_iterations > 0:
            remaining = min(remaining, cfg.fine_iterations)
        est = _Estimate.from_matrix(est.matrix())

    # stage 2: all points, to the full tolerance
    _iterate(_Stage(src, 1, cfg.eps_translation, cfg.eps_rotation, remaining, prior), tgt, cfg, est, states)
    iterations += est.iterations
    if (
        coarse
        and cfg.fine_iterations > 0
        and not est.converged
        and not est.reason
        and est.iterations == remaining
    ):
        # the capped fine stage counts as converged once its updates are below the coarse tolerance
        est.converged = est.step[0] < cfg.coarse_eps and est.step[1] < cfg.coarse_eps
    return _result(src, tgt, cfg, est, iterations, states)


# --------------------------------------------------------------------------- the final pass
@dataclass
class _Fit:
    """The correspondences at the final estimate, summed up for :func:`_result`."""

    n: int  # correspondences
    rmse: float  # metres
    centre: np.ndarray  # (2,) weighted centroid of the matched source points, metres
    spread: float  # their RMS distance from it, metres (1 when zero)
    Hl: np.ndarray  # (3, 3) point-to-line constraint Hessian about the centre
    H: np.ndarray  # (3, 3) Gauss–Newton Hessian of the metric (for the covariance)
    sigma2: float  # residual variance, m²


def _result(src, tgt: ICPTarget, cfg: ICPConfig, est: _Estimate, iterations: int, states) -> ICPResult:
    """Quality, covariance and degeneracy of the final estimate.

    After convergence the last update was below the tolerances, so the last
    iteration's correspondences are re-evaluated at the final ``T`` instead
    of searching again.
    """
    T = est.matrix()
    reason = est.reason
    fit = _fit_plain(src, tgt, cfg, est, T) if est.nearest is not None else _fit(src, tgt, cfg, est, T)
    if isinstance(fit, int):
        nan3 = np.full((3, 3), np.nan)
        why = reason or f"only {fit} correspondences at the final estimate (need {cfg.min_points})"
        return ICPResult(
            T, iterations, False, np.nan, fit / len(src), fit, nan3, nan3, 0.0, True, why, cfg, states
        )
    # the constraint Hessian with dθ in metres (× spread), per correspondence
    a, b, c, e, f, i = fit.Hl[0, 0], fit.Hl[0, 1], fit.Hl[0, 2], fit.Hl[1, 1], fit.Hl[1, 2], fit.Hl[2, 2]
    s3, n = 1.0 / fit.spread, max(fit.n, 1)
    hn = (a / n, b / n, c * s3 / n, e / n, f * s3 / n, i * s3 * s3 / n)
    Hn = np.array([[hn[0], hn[1], hn[2]], [hn[1], hn[3], hn[4]], [hn[2], hn[4], hn[5]]])
    lo, mid, hi = eig3_sym(hn)
    condition = lo / hi if hi > 0 else 0.0
    degenerate = condition < cfg.degeneracy_threshold
    eig, weak = np.array([lo, mid, hi]), None
    if degenerate:  # the directions it leaves open: the eigenvectors
        eig, vec = np.linalg.eigh(Hn)
        condition = float(eig[0] / eig[-1]) if eig[-1] > 0 else 0.0
        degenerate = condition < cfg.degeneracy_threshold
        weak = eig < cfg.degeneracy_threshold * eig[-1] if eig[-1] > 0 else np.ones(3, bool)
    if degenerate and not reason:
        reason = (
            f"degenerate geometry: constraint eigenvalue ratio {condition:.2e} below "
            f"{cfg.degeneracy_threshold:g} (e.g. a featureless corridor)"
        )
    # covariance of [dx, dy, yaw]
    cov_local = _covariance_local(fit, degenerate)
    # local perturbation (about the centre, target frame) -> pose parameters of T
    tx, ty = T[0, 2] - fit.centre[0], T[1, 2] - fit.centre[1]
    A = np.array([[1.0, 0.0, -ty], [0.0, 1.0, tx], [0.0, 0.0, 1.0]])
    cov = A @ cov_local @ A.T
    return ICPResult(
        T=T,
        iterations=iterations,
        converged=est.converged,
        rmse=fit.rmse,
        inlier_fraction=fit.n / len(src),
        n_inliers=fit.n,
        covariance=cov,
        hessian=Hn,
        condition=condition,
        degenerate=degenerate,
        reason=reason,
        config=cfg,
        history=states,
        eigenvalues=eig,
        degenerate_directions=vec[:, weak] if degenerate else np.zeros((3, 0)),
        remapped=bool(degenerate and cfg.degeneracy_remap and cfg.method == "p2l"),
    )


def _covariance_local(fit: _Fit, degenerate: bool) -> np.ndarray:
    """``σ² H⁻¹`` (3, 3): closed form, or LAPACK for degenerate geometry (NaN when singular)."""
    H = fit.H
    inv = None if degenerate else inv3_sym((H[0, 0], H[0, 1], H[0, 2], H[1, 1], H[1, 2], H[2, 2]))
    if inv is not None:
        a, b, c, e, f, i = inv
        return fit.sigma2 * np.array([[a, b, c], [b, e, f], [c, f, i]])
    try:
        return fit.sigma2 * np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return np.full((3, 3), np.nan)


def _fit(src, tgt: ICPTarget, cfg: ICPConfig, est: _Estimate, T: np.ndarray) -> _Fit | int:
    """The correspondences at ``T`` and their sums (any configuration); their number when too few."""
    normals, normal_ok = tgt.normals(cfg.normal_k, cfg.normal_radius, cfg.normal_flatness)
    if est.converged and est.matches is not None:
        si, di = est.matches
        p = src[si] @ T[:2, :2].T + T[:2, 2]
        if cfg.method == "p2l":
            r = np.einsum("ij,ij->i", normals[di], p - tgt.points[di])
        else:
            r = np.linalg.norm(p - tgt.points[di], axis=1)
    else:
        moved = src @ T[:2, :2].T + T[:2, 2]
        m = _match(moved, tgt, cfg, normals if cfg.method == "p2l" else None, normal_ok)
        si, di, r, p = m.src, m.dst, m.residual, m.points
    if len(si) < max(cfg.min_points, 4):
        return len(si)
    w = _weights(r, cfg)
    centre = w @ p / w.sum()
    rmse = float(np.sqrt(np.mean(r * r)))
    # constraint Hessian from the target's lines, whatever the metric
    wl = None if cfg.robust == "none" else w
    if cfg.method == "p2l":
        Hl, _ = p2l_system(p, normals[di], r, wl, centre)
    else:
        ok = normal_ok[di]
        Hl, _ = p2l_system(p[ok], normals[di][ok], r[ok], w[ok], centre)
    spread = float(np.sqrt(np.mean(np.sum((p - centre) ** 2, axis=1)))) or 1.0
    if cfg.method == "p2l":
        H, dof = Hl, max(len(r) - 3, 1)
    else:
        H, dof = p2p_hessian(p, w, centre), max(2 * len(r) - 3, 1)
    return _Fit(len(si), rmse, centre, spread, Hl, H, float(w @ (r * r)) / dof)


def _fit_plain(src, tgt: ICPTarget, cfg: ICPConfig, est: _Estimate, T: np.ndarray) -> _Fit | int:
    """:func:`_fit` after :func:`_iterate_plain`: its pair finder and one Gram matrix of the pairs."""
    matches = est.matches if est.converged else None
    k, G, rr = est.nearest.final((T[0, 0], T[1, 0], T[0, 2], T[1, 2]), matches)
    if k < max(cfg.min_points, 4):
        return k
    h, _, centre, spread = p2l_system_gram(G)  # rows with an unusable normal have n = 0: no constraint
    a, b, c, e, f, i = h
    Hl = np.array([[a, b, c], [b, e, f], [c, f, i]])
    if cfg.method == "p2l":
        rr, H, dof = G[6][6], Hl, max(k - 3, 1)
    else:
        dof = max(2 * k - 3, 1)
        # p2p_hessian with unit weights: sums of d = p − centre
        sx, sy = G[0][1] - k * centre[0], G[0][2] - k * centre[1]
        ss = G[1][1] + G[2][2] - k * (centre[0] * centre[0] + centre[1] * centre[1])
        H = np.array([[k, 0.0, -sy], [0.0, k, sx], [-sy, sx, ss]])
    return _Fit(k, math.sqrt(rr / k), np.array(centre), spread, Hl, H, rr / dof)
