"""The sparse normal equations of a pose graph: pattern, vectorised assembly, solve.

``H Δ = −b`` with ``H = Σ Jᵀ w Ω J`` and ``b = Σ Jᵀ w Ω e`` over the edges.  The
row and column of every 3×3 block entry are computed once per graph; each
linearisation then builds ``H`` in one COO → CSC conversion (duplicates summed)
and ``b`` with one ``bincount``, with no Python loop over edges.  ``H`` is
solved by SuperLU with a minimum-degree ordering of ``Hᵀ + H`` and no pivoting
(it is symmetric positive definite once the gauge is fixed).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .graph import PoseGraphError

__all__ = ["NormalEquations", "check_connected", "solve_spd"]

FloatArray = NDArray[np.float64]


class NormalEquations:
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


def check_connected(n_nodes: int, fixed: set[int], i: NDArray, j: NDArray) -> None:
    """Raise unless every node is linked through enabled edges to a fixed node."""
    from scipy.sparse.csgraph import connected_components  # scipy.sparse.csgraph: slow to import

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


def solve_spd(H: sp.csc_matrix, rhs: FloatArray) -> FloatArray:
    """Solve the symmetric positive-definite system ``H x = rhs`` by sparse LU."""
    try:
        lu = spla.splu(H, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        out = lu.solve(rhs)
    except RuntimeError as exc:  # SuperLU: exactly singular
        raise PoseGraphError(f"singular pose-graph system ({exc})") from None
    if not np.all(np.isfinite(out)):
        raise PoseGraphError("pose-graph solve produced NaN or inf: the system is singular or ill-posed")
    return out
