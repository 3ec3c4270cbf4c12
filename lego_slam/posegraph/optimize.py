"""Sparse Gauss–Newton and Levenberg–Marquardt for SE(2) pose graphs.

The unknowns are the free node poses ``[x, y, yaw]`` (additive updates, the
yaw wrapped after each step).  Each edge contributes the standard SE(2)
error ``e_ij = t2v(Z_ij⁻¹ (X_i⁻¹ X_j))`` with analytic Jacobians
``A = ∂e/∂x_i`` and ``B = ∂e/∂x_j`` (Grisetti, Kümmerle, Stachniss, Burgard,
"A tutorial on graph-based SLAM", 2010)::

    M = R(θ_z)ᵀ R(θ_i)ᵀ,   u = R(θ_i)ᵀ (t_j − t_i)
    A = [[−M, R(θ_z)ᵀ [u_y, −u_x]ᵀ], [0, 0, −1]],   B = [[M, 0], [0, 0, 1]]

The normal equations ``H Δ = −b`` with ``H = Σ Jᵀ w Ω J`` and ``b = Σ Jᵀ w Ω e``
are assembled in one vectorised COO construction per linearisation and solved
by a sparse LU (SuperLU, minimum-degree ordering on ``Hᵀ + H``).  Steps are
chosen by Powell's dogleg (default), Levenberg–Marquardt or plain Gauss–Newton.  Robust kernels
(:mod:`lego_slam.posegraph.kernels`) enter through the weights ``w``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from lego_slam.geometry import wrap_angle

from .graph import PoseGraph, PoseGraphError, edge_errors
from .kernels import DEFAULT_WIDTH, KERNELS, kernel_cost, kernel_weight

__all__ = ["OptimizationResult", "OptimizerParams", "errors", "linearize", "log_chart", "optimize"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class OptimizerParams:
    """Settings of :func:`optimize`.

    Attributes
    ----------
    method : {"dogleg", "lm", "gn"}
        Powell's dogleg trust region (default: Gauss–Newton steps where the model
        holds, a safe descent otherwise), Levenberg–Marquardt, or plain Gauss–Newton
        (every step accepted).
    max_iterations : int
        Step proposals at most (rejected LM / dogleg steps count too).
    rel_tol : float
        Stop when an accepted step lowers the cost by less than ``rel_tol × cost``.
    step_tol : float
        Stop when the largest component of a step is below ``step_tol`` (metres / radians).
    abs_tol : float
        Stop when the cost falls below this.
    kernel : {"none", "huber", "cauchy", "dcs"}
        Robust kernel for the edges it applies to.
    kernel_width : float or None
        Huber δ and Cauchy c in units of √χ²; DCS Φ in units of χ².  ``None``:
        :data:`lego_slam.posegraph.kernels.DEFAULT_WIDTH`.
    robust_edges : {"flagged", "loop", "all"}
        Which edges the kernel applies to: those with ``Edge.robust`` set
        (loop closures by default), every loop edge, or every edge.
    error : {"t2v", "log"}
        Edge error: the standard ``t2v`` (g2o) or the SE(2) logarithm (GTSAM), see :func:`linearize`.
    lambda_init : float
        Initial LM damping λ: the damped system is ``(H + λ diag(H)) Δ = −b`` (Marquardt's
        scale-invariant form, needed when information entries span 10¹² as in intel.g2o).
    lambda_max : float
        LM gives up (not converged) when the damping exceeds this.
    radius_init : float
        Initial dogleg trust-region radius (Euclidean norm of the step over all free poses).
    """

    method: str = "dogleg"
    max_iterations: int = 100
    rel_tol: float = 1e-10
    step_tol: float = 1e-10
    abs_tol: float = 1e-20
    kernel: str = "none"
    kernel_width: float | None = None
    robust_edges: str = "flagged"
    error: str = "t2v"
    lambda_init: float = 1e-6
    lambda_max: float = 1e12
    radius_init: float = 1.0

    def width(self) -> float:
        return DEFAULT_WIDTH[self.kernel] if self.kernel_width is None else float(self.kernel_width)


@dataclass
class OptimizationResult:
    """What :func:`optimize` returns.

    Attributes
    ----------
    poses : (N, 3) float
        Optimised node poses ``[x, y, yaw]`` (map frame; fixed nodes unchanged).
    chi2 : list of float
        Plain ``Σ eᵀΩe`` over the enabled edges at the start and after every iteration.
    cost : list of float
        The robust cost ``Σ ρ(eᵀΩe)`` the optimiser minimises, same indexing (equal to
        ``chi2`` without a kernel).
    iterations : int
        Step proposals made (accepted or rejected); ``len(chi2) - 1`` were accepted.
    time : float
        Wall-clock seconds.
    converged : bool
        A convergence test (relative cost decrease, step size, absolute cost) was met.
    message : str
        Why the optimiser stopped.
    errors : (E, 3) float
        Final errors of every edge of the graph (disabled ones too), ``[dx, dy, dyaw]``.
    edge_chi2 : (E,) float
        Final ``eᵀΩe`` of every edge.
    weights : (E,) float
        Final robust weights in ``[0, 1]`` (1 without a kernel, 0 for disabled edges).
    params : OptimizerParams
    """

    poses: FloatArray
    chi2: list[float]
    cost: list[float]
    iterations: int
    time: float
    converged: bool
    message: str
    errors: FloatArray
    edge_chi2: FloatArray
    weights: FloatArray
    params: OptimizerParams = field(default_factory=OptimizerParams)

    @property
    def final_chi2(self) -> float:
        return self.chi2[-1]


def log_chart(e: FloatArray) -> tuple[FloatArray, FloatArray]:
    """SE(2) logarithm of relative poses given as ``t2v`` vectors, and its Jacobian.

    ``Log([t, θ]) = [V(θ)⁻¹ t, θ]`` with ``V(θ)⁻¹ = α I − (θ/2) J``,
    ``α = (θ/2) cot(θ/2)``, ``J`` the 90° rotation: GTSAM's ``Pose2.Logmap``,
    the error its ``BetweenFactorPose2`` uses.

    Parameters
    ----------
    e : (E, 3) float
        ``[tx, ty, θ]`` with θ in ``[-π, π)``.

    Returns
    -------
    log : (E, 3) float
    F : (E, 3, 3) float
        ``∂ log / ∂ e``.
    """
    tx, ty, th = e[:, 0], e[:, 1], e[:, 2]
    h = 0.5 * th
    small = np.abs(th) < 1e-4
    hs = np.where(small, 1.0, h)
    alpha = np.where(small, 1.0 - th * th / 12.0, hs / np.tan(hs))
    dalpha = np.where(small, -th / 6.0, 0.5 / np.tan(hs) - 0.5 * hs / np.sin(hs) ** 2)
    log = np.stack([alpha * tx + h * ty, alpha * ty - h * tx, th], -1)
    F = np.zeros((len(e), 3, 3))
    F[:, 0, 0], F[:, 0, 1], F[:, 1, 0], F[:, 1, 1], F[:, 2, 2] = alpha, h, -h, alpha, 1.0
    F[:, 0, 2] = dalpha * tx + 0.5 * ty
    F[:, 1, 2] = dalpha * ty - 0.5 * tx
    return log, F


def errors(poses: FloatArray, i: NDArray, j: NDArray, z: FloatArray, error: str = "t2v") -> FloatArray:
    """``(E, 3)`` edge errors in the chosen chart (``"t2v"`` or ``"log"``, see :func:`linearize`)."""
    e = edge_errors(poses, i, j, z)
    return log_chart(e)[0] if error == "log" else e


def linearize(
    poses: FloatArray, i: NDArray, j: NDArray, z: FloatArray, error: str = "t2v"
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Errors and Jacobians of ``E`` edges.

    Parameters
    ----------
    poses : (N, 3) float
    i, j : (E,) int
        Edge end nodes.
    z : (E, 3) float
        Measurements (pose of ``j`` in the frame of ``i``).
    error : {"t2v", "log"}
        ``"t2v"``: the standard error ``t2v(Z⁻¹ X_i⁻¹ X_j)`` of g2o and the
        graph-SLAM tutorial; ``"log"``: ``Log(Z⁻¹ X_i⁻¹ X_j)`` as GTSAM does.
        The two agree to first order and have slightly different minima.

    Returns
    -------
    e : (E, 3) float
        The errors, angle wrapped.
    A, B : (E, 3, 3) float
        ``∂e/∂x_i`` and ``∂e/∂x_j``.
    """
    xi, xj = poses[i], poses[j]
    ci, si = np.cos(xi[:, 2]), np.sin(xi[:, 2])
    cz, sz = np.cos(z[:, 2]), np.sin(z[:, 2])
    dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
    ux, uy = ci * dx + si * dy, -si * dx + ci * dy
    wx, wy = ux - z[:, 0], uy - z[:, 1]
    e = np.stack([cz * wx + sz * wy, -sz * wx + cz * wy, wrap_angle(xj[:, 2] - xi[:, 2] - z[:, 2])], -1)
    c, s = np.cos(xi[:, 2] + z[:, 2]), np.sin(xi[:, 2] + z[:, 2])
    n = len(i)
    B = np.zeros((n, 3, 3))
    B[:, 0, 0], B[:, 0, 1], B[:, 1, 0], B[:, 1, 1], B[:, 2, 2] = c, s, -s, c, 1.0
    A = -B
    A[:, 0, 2] = cz * uy - sz * ux
    A[:, 1, 2] = -sz * uy - cz * ux
    if error == "log":
        e, F = log_chart(e)
        A, B = F @ A, F @ B
    return e, A, B


class _System:
    """Sparsity pattern of the normal equations, computed once per graph."""

    def __init__(self, n_nodes: int, fixed: set[int], i: NDArray, j: NDArray):
        var = np.full(n_nodes, -1, dtype=np.int64)
        free = np.setdiff1d(np.arange(n_nodes), np.fromiter(fixed, dtype=np.int64, count=len(fixed)))
        var[free] = np.arange(len(free))
        self.free, self.n = free, 3 * len(free)
        vi, vj = var[i], var[j]
        r3 = np.arange(3)
        # blocks (i,i), (i,j), (j,i), (j,j): rows/cols of every 3x3 entry, shape (4, E, 3, 3)
        vr = np.stack([vi, vi, vj, vj])[:, :, None, None]
        vc = np.stack([vi, vj, vi, vj])[:, :, None, None]
        rows = np.broadcast_to(3 * vr + r3[:, None], (4, len(i), 3, 3))
        cols = np.broadcast_to(3 * vc + r3[None, :], (4, len(i), 3, 3))
        self.hmask = ((vr >= 0) & (vc >= 0)).repeat(3, 2).repeat(3, 3).ravel()
        self.rows, self.cols = rows.ravel()[self.hmask], cols.ravel()[self.hmask]
        bi = (3 * vi[:, None] + r3).ravel()
        bj = (3 * vj[:, None] + r3).ravel()
        bidx = np.concatenate([bi, bj])
        self.bmask = bidx >= 0
        self.bidx = bidx[self.bmask]

    def assemble(self, e: FloatArray, A: FloatArray, B: FloatArray, om: FloatArray):
        """``H`` (sparse CSC) and ``b`` of the weighted information matrices ``om`` ``(E, 3, 3)``."""
        oA, oB = om @ A, om @ B
        At, Bt = A.transpose(0, 2, 1), B.transpose(0, 2, 1)
        blocks = np.stack([At @ oA, At @ oB, Bt @ oA, Bt @ oB])
        H = sp.csc_matrix((blocks.ravel()[self.hmask], (self.rows, self.cols)), shape=(self.n, self.n))
        oe = np.einsum("eab,eb->ea", om, e)
        bvals = np.concatenate(
            [np.einsum("eba,eb->ea", A, oe).ravel(), np.einsum("eba,eb->ea", B, oe).ravel()]
        )
        b = np.bincount(self.bidx, weights=bvals[self.bmask], minlength=self.n)
        return H, b


def _check_connected(n_nodes: int, fixed: set[int], i: NDArray, j: NDArray) -> None:
    """Raise unless every node is linked through enabled edges to a fixed node."""
    from scipy.sparse.csgraph import connected_components

    adj = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n_nodes, n_nodes))
    _, label = connected_components(adj, directed=False)
    anchored = np.isin(label, label[sorted(fixed)])
    if not anchored.all():
        bad = np.flatnonzero(~anchored)
        listed = ", ".join(map(str, bad[:10])) + (" ..." if len(bad) > 10 else "")
        raise PoseGraphError(
            f"{len(bad)} node(s) not connected to a fixed node (gauge undetermined): "
            f"node {listed}; add edges or fix a node of each part"
        )


def _solve(H: sp.csc_matrix, rhs: FloatArray) -> FloatArray:
    """Solve the symmetric positive-definite system ``H x = rhs`` by sparse LU."""
    try:
        lu = spla.splu(H, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        out = lu.solve(rhs)
    except RuntimeError as exc:  # SuperLU: exactly singular
        raise PoseGraphError(f"singular pose-graph system ({exc})") from None
    if not np.all(np.isfinite(out)):
        raise PoseGraphError("pose-graph solve produced NaN or inf: the system is singular or ill-posed")
    return out


def _dogleg(h_gn: FloatArray, h_sd: FloatArray, radius: float) -> FloatArray:
    """Powell's dogleg step inside a trust region of ``radius`` (Euclidean norm)."""
    n_gn = float(np.linalg.norm(h_gn))
    if n_gn <= radius:
        return h_gn
    n_sd = float(np.linalg.norm(h_sd))
    if n_sd >= radius or n_sd == 0.0:
        return h_sd * (radius / n_sd) if n_sd > 0 else h_gn * (radius / n_gn)
    d = h_gn - h_sd
    a, b2, c = float(d @ d), 2.0 * float(h_sd @ d), n_sd * n_sd - radius * radius
    beta = (-b2 + np.sqrt(b2 * b2 - 4.0 * a * c)) / (2.0 * a)
    return h_sd + beta * d


def optimize(
    graph: PoseGraph, params: OptimizerParams | None = None, *, initial: ArrayLike | None = None, **overrides
) -> OptimizationResult:
    """Optimise the node poses of ``graph`` (the graph itself is left unchanged).

    Parameters
    ----------
    graph : PoseGraph
    params : OptimizerParams, optional
    initial : (N, 3) float, optional
        Initial guess (default: the graph's node poses).
    **overrides
        Fields of :class:`OptimizerParams` to change, e.g. ``kernel="dcs"``.

    Returns
    -------
    OptimizationResult

    Raises
    ------
    PoseGraphError
        Empty graph, or a singular system (a node not connected to a fixed one).
    """
    p = replace(params or OptimizerParams(), **overrides)
    if p.method not in ("dogleg", "lm", "gn"):
        raise PoseGraphError(f"method must be 'dogleg', 'lm' or 'gn', got {p.method!r}")
    if p.kernel not in KERNELS:
        raise PoseGraphError(f"unknown robust kernel {p.kernel!r}; choose one of {KERNELS}")
    if p.error not in ("t2v", "log"):
        raise PoseGraphError(f"error must be 't2v' or 'log', got {p.error!r}")
    if p.robust_edges not in ("flagged", "loop", "all"):
        raise PoseGraphError(f"robust_edges must be 'flagged', 'loop' or 'all', got {p.robust_edges!r}")
    t0 = time.perf_counter()
    x = graph.poses if initial is None else np.array(initial, dtype=float)
    if graph.n_nodes == 0 or x.shape != (graph.n_nodes, 3):
        raise PoseGraphError(
            f"need (N, 3) poses for a non-empty graph, got {x.shape} for {graph.n_nodes} nodes"
        )
    ea_all = graph.edge_arrays(include_disabled=True)
    on = ea_all.enabled
    ei, ej, ez, eom = ea_all.i[on], ea_all.j[on], ea_all.z[on], ea_all.information[on]
    robust = {"flagged": ea_all.robust, "loop": ea_all.loop, "all": np.ones_like(on)}[p.robust_edges][on]
    if p.kernel == "none":
        robust = np.zeros_like(robust)
    width = p.width()
    fixed = set(graph.fixed) or {0}
    _check_connected(graph.n_nodes, fixed, ei, ej)
    system = _System(graph.n_nodes, fixed, ei, ej)
    free = system.free

    def evaluate(poses):
        e = errors(poses, ei, ej, ez, p.error)
        s = np.einsum("ea,eab,eb->e", e, eom, e)
        cost = np.where(robust, kernel_cost(p.kernel, s, width), s) if p.kernel != "none" else s
        return e, s, float(cost.sum())

    _, s, cost = evaluate(x)
    chi2s, costs = [float(s.sum())], [cost]
    lam, nu, radius = p.lambda_init, 2.0, p.radius_init
    converged, message, it = False, "maximum iterations reached", 0
    if cost <= p.abs_tol:
        converged, message = True, "cost below abs_tol"
    lin: dict | None = None  # linear system at the current x
    while not converged and it < p.max_iterations and system.n > 0:
        it += 1
        if lin is None:
            e, A, B = linearize(x, ei, ej, ez, p.error)
            w = np.where(robust, kernel_weight(p.kernel, s, width), 1.0)
            H, b = system.assemble(e, A, B, eom * w[:, None, None])
            lin = {"H": H, "b": b}
            if p.method != "lm":
                lin["gn"] = _solve(H, -b)
            if p.method == "dogleg":
                curv = float(b @ (H @ b))
                lin["sd"] = -(float(b @ b) / curv) * b if curv > 0 else np.zeros_like(b)
        H, b = lin["H"], lin["b"]
        if p.method == "gn":
            step = lin["gn"]
        elif p.method == "lm":
            damp = np.maximum(H.diagonal(), 1e-12 * float(H.diagonal().max()))
            step = _solve((H + sp.diags(lam * damp, format="csc")).tocsc(), -b)
        else:
            step = _dogleg(lin["gn"], lin["sd"], radius)
        xn = x.copy()
        xn[free] += step.reshape(-1, 3)
        xn[:, 2] = wrap_angle(xn[:, 2])
        _, sn, cost_n = evaluate(xn)
        pred = -float(2.0 * b @ step + step @ (H @ step))
        gain = (cost - cost_n) / pred if pred > 0 else -1.0
        small_step = float(np.abs(step).max()) < p.step_tol
        if p.method == "gn" or gain > 0:
            rel = (cost - cost_n) / max(cost, 1e-300)
            x, s, cost, lin = xn, sn, cost_n, None
            chi2s.append(float(sn.sum()))
            costs.append(cost)
            if p.method == "lm":
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
                nu = 2.0
            elif p.method == "dogleg":
                if gain > 0.75:
                    radius = max(radius, 3.0 * float(np.linalg.norm(step)))
                elif gain < 0.25:
                    radius *= 0.5
            if abs(rel) < p.rel_tol:
                converged, message = True, "relative cost decrease below rel_tol"
            elif small_step:
                converged, message = True, "step below step_tol"
            elif cost <= p.abs_tol:
                converged, message = True, "cost below abs_tol"
        else:
            if small_step or abs(cost - cost_n) <= p.rel_tol * max(cost, 1e-300):
                converged, message = True, "no further decrease possible (at a minimum)"
            elif p.method == "lm":
                lam *= nu
                nu *= 2.0
                if lam > p.lambda_max:
                    message = "damping exceeded lambda_max without decrease"
                    break
            else:
                radius = 0.5 * float(np.linalg.norm(step))
                if radius < p.step_tol:
                    message = "trust region collapsed without decrease"
                    break
    if system.n == 0:
        converged, message = True, "every node is fixed"
    e_all = errors(x, ea_all.i, ea_all.j, ea_all.z, p.error)
    s_all = np.einsum("ea,eab,eb->e", e_all, ea_all.information, e_all)
    w_all = np.zeros(len(s_all))
    w_on = np.where(robust, kernel_weight(p.kernel, s_all[on], width), 1.0)
    w_all[on] = w_on
    return OptimizationResult(
        poses=x,
        chi2=chi2s,
        cost=costs,
        iterations=it,
        time=time.perf_counter() - t0,
        converged=converged,
        message=message,
        errors=e_all,
        edge_chi2=s_all,
        weights=w_all,
        params=p,
    )
