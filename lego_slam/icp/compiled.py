"""The plain ICP loop's pairs, compiled with numba where it is installed (same results as numpy).

:func:`lego_slam.icp.core.icp` takes its plain loop (nearest-neighbour pairs, no
trimming, no robust kernel) through one call per iteration that moves the
source, pairs every point with its nearest target point inside the gate (a KD-tree
of the target built here, ``LEAF`` points a leaf), keeps one pair per target point
for ``correspondence="unique"`` and sums the pairs into the
7×7 Gram matrix the step is solved from.  Without numba the same functions run as
plain Python (slow: tests only), and :mod:`lego_slam.icp.core` uses its numpy pair
finder instead.  Importing this module imports numba (about half a second), so
:mod:`lego_slam.icp.core` imports it only when the plain loop runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .config import ICPConfig
    from .core import ICPTarget

try:  # optional: compiled kernels, same results as the numpy pair finder
    import numba
except ImportError:
    numba = None

__all__ = [
    "CompiledPairs",
    "kd_build",
    "kd_final",
    "kd_iterate",
    "kd_lines",
    "kd_match",
    "kd_nearest",
    "kd_pairs",
    "numba",
]


def _compiled(fn):
    """``fn`` compiled by numba where it is installed (cached on disk), else ``fn`` itself."""
    return fn if numba is None else numba.njit(cache=True, nogil=True)(fn)


LEAF = 8  # points per leaf of the compiled KD-tree


@_compiled
def kd_build(pts):
    """A 2D KD-tree of ``pts (M, 2)``: ``(order (M,), nodes (n, 5), split (n,))``.

    Node ``i`` holds the points ``order[lo:hi]`` (``nodes[i] = [lo, hi, dim,
    left, right]``, ``left = -1`` for a leaf) and splits them at the median
    ``split[i]`` along ``dim``, the wider side of their bounding box.
    """
    m = pts.shape[0]
    order = np.arange(m)
    cap = 4 * (m // LEAF + 1) + 1
    nodes = np.full((cap, 5), -1, np.int64)
    split = np.zeros(cap)
    nodes[0, 0], nodes[0, 1] = 0, m
    n, sp = 1, 1
    stack = np.zeros(128, np.int64)
    while sp > 0:
        sp -= 1
        i = stack[sp]
        a, b = nodes[i, 0], nodes[i, 1]
        if b - a <= LEAF:
            continue
        x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
        for t in range(a, b):
            px, py = pts[order[t], 0], pts[order[t], 1]
            x0, x1, y0, y1 = min(x0, px), max(x1, px), min(y0, py), max(y1, py)
        d = 0 if x1 - x0 >= y1 - y0 else 1
        sub = order[a:b].copy()
        order[a:b] = sub[np.argsort(pts[sub, d], kind="mergesort")]
        mid = (a + b) // 2
        nodes[i, 2], split[i] = d, pts[order[mid], d]
        nodes[i, 3], nodes[i, 4] = n, n + 1
        nodes[n, 0], nodes[n, 1], nodes[n + 1, 0], nodes[n + 1, 1] = a, mid, mid, b
        stack[sp], stack[sp + 1] = n, n + 1
        n, sp = n + 2, sp + 2
    return order, nodes[:n], split[:n]


@_compiled
def kd_lines(tp, normals, ok, order):
    """``(rows (M, 3), ok (M,))`` in tree order: ``[nₓ, n_y, nᵀq]``, zero where the normal is unusable."""
    m = tp.shape[0]
    rows = np.zeros((m, 3))
    usable = np.zeros(m, np.bool_)
    for t in range(m):
        j = order[t]
        if ok[j]:
            nx, ny = normals[j, 0], normals[j, 1]
            rows[t, 0], rows[t, 1], rows[t, 2] = nx, ny, nx * tp[t, 0] + ny * tp[t, 1]
            usable[t] = True
    return rows, usable


@_compiled
def kd_nearest(qx, qy, best, tree, stack, lower):
    """Nearest point of the tree to ``(qx, qy)`` closer than ``best = (d², row)``: ``(d², row)`` (row −1: none).

    ``tree = (points in tree order, nodes, split)`` (:func:`kd_build`);
    ``stack``, ``lower`` are scratch arrays of 64.
    """
    tp, nodes, split = tree
    best2, row = best
    stack[0], lower[0], sp = 0, 0.0, 1
    while sp > 0:
        sp -= 1
        if lower[sp] >= best2:
            continue
        i = stack[sp]
        while nodes[i, 3] >= 0:
            diff = (qx if nodes[i, 2] == 0 else qy) - split[i]
            near, far = (nodes[i, 3], nodes[i, 4]) if diff < 0 else (nodes[i, 4], nodes[i, 3])
            stack[sp], lower[sp] = far, diff * diff
            sp += 1
            i = near
        for t in range(nodes[i, 0], nodes[i, 1]):
            dx, dy = qx - tp[t, 0], qy - tp[t, 1]
            d2 = dx * dx + dy * dy
            if d2 < best2:
                best2, row = d2, t
    return best2, row


@_compiled
def kd_pairs(src, pose, tree, lines, state, G):
    """Move ``src (N, 2)`` by ``pose = (c, s, x, y, gate²)``, pair each point with its nearest target
    point inside the gate, keep the usable pairs and sum them up: their number.

    ``lines = (rows (M, 3) or (0, 3), usable (M,), order (M,))`` in tree
    order: ``[nₓ, n_y, nᵀq]`` for point-to-line, empty for point-to-point.
    ``state = (prev (N,), si (N,), di (N,), d2 (N,), owner (M,) or (0,))``: each
    point's last partner (tree row, −1 none; it seeds the search), the pairs
    found (source rows, target rows), and for one-to-one pairs (``owner`` of
    length M, all −1 between calls) each point's squared distance and each
    target row's closest source point: a target row keeps only that one (the
    first in source order on a tie, as a stable sort by distance does).  ``G
    (7, 7)`` receives the upper triangle of the Gram matrix of the rows
    ``[1, pₓ, p_y, qₓ, q_y]`` or ``[1, pₓ, p_y, nₓ, n_y, n × p, r]``.
    """
    c, s, x, y, gate2 = pose
    rows, usable, order = lines
    prev, si, di, dist2, owner = state
    tp = tree[0]
    p2l = rows.shape[0] > 0
    unique = owner.shape[0] > 0
    stack, lower, w = np.zeros(64, np.int64), np.zeros(64), np.zeros(7)
    G[:, :] = 0.0
    w[0] = 1.0
    n = src.shape[0]
    for i in range(n):
        px = src[i, 0] * c - src[i, 1] * s + x
        py = src[i, 0] * s + src[i, 1] * c + y
        best2, row = gate2, -1
        j = prev[i]
        if j >= 0:
            dx, dy = px - tp[j, 0], py - tp[j, 1]
            if dx * dx + dy * dy < gate2:
                best2, row = dx * dx + dy * dy, j
        best2, row = kd_nearest(px, py, (best2, row), tree, stack, lower)
        prev[i] = row
        if unique:
            dist2[i] = best2
            if row >= 0 and (owner[row] < 0 or best2 < dist2[owner[row]]):
                owner[row] = i
    k = 0
    for i in range(n):
        row = prev[i]
        if row < 0 or not usable[row]:
            continue
        if unique and owner[row] != i:
            continue
        si[k], di[k] = i, order[row]
        k += 1
        px = src[i, 0] * c - src[i, 1] * s + x
        py = src[i, 0] * s + src[i, 1] * c + y
        w[1], w[2] = px, py
        if p2l:
            nx, ny = rows[row, 0], rows[row, 1]
            w[3], w[4], w[5], w[6] = nx, ny, ny * px - nx * py, nx * px + ny * py - rows[row, 2]
        else:
            w[3], w[4] = tp[row, 0], tp[row, 1]
        for a in range(7):
            for b in range(a, 7):
                G[a, b] += w[a] * w[b]
    if unique:
        for i in range(n):
            if prev[i] >= 0:
                owner[prev[i]] = -1
    return k


@_compiled
def kd_match(moved, tree, lines, gate2, owner):
    """Each moved point's nearest target point inside the gate, one-to-one when ``owner`` is given,
    with a usable normal: ``(candidates, si (K,), di (K,))``.

    ``moved (N, 2)`` are source points in the target frame, ``tree`` the target's
    (:func:`kd_build`), ``lines = (usable (M,), order (M,))`` in tree order: whether
    a row's normal is usable and its target index; ``gate2`` the squared gate
    (pairs strictly inside it).  ``owner`` is ``(M,)`` of −1 for one-to-one pairs
    (each target point keeps its closest source point, the first in source order on
    a tie: what a stable sort by distance keeps; left all −1 again) or ``(0,)`` for
    nearest-neighbour pairs.  ``candidates`` counts the pairs inside the gate before
    the one-to-one filter; ``si`` ascending source rows, ``di`` their target indices
    (rows with an unusable normal dropped after the one-to-one filter).
    """
    usable, order = lines
    n = moved.shape[0]
    unique = owner.shape[0] > 0
    stack, lower = np.zeros(64, np.int64), np.zeros(64)
    rows = np.empty(n, np.int64)
    d2 = np.empty(n)
    candidates = 0
    for i in range(n):
        best2, row = kd_nearest(moved[i, 0], moved[i, 1], (gate2, -1), tree, stack, lower)
        rows[i], d2[i] = row, best2
        if row >= 0:
            candidates += 1
            if unique and (owner[row] < 0 or best2 < d2[owner[row]]):
                owner[row] = i
    si = np.empty(candidates, np.int64)
    di = np.empty(candidates, np.int64)
    k = 0
    for i in range(n):
        row = rows[i]
        if row < 0 or (unique and owner[row] != i) or not usable[row]:
            continue
        si[k], di[k] = i, order[row]
        k += 1
    if unique:
        for i in range(n):
            if rows[i] >= 0:
                owner[rows[i]] = -1
    return candidates, si[:k], di[:k]


@_compiled
def kd_final(src, pose, pairs, tree, lines, G):
    """The final pass's sums of :func:`kd_pairs`' pairs: ``G`` (point-to-line rows, whatever the metric)
    and the return value ``Σ‖p − q‖²``.

    ``pose = (c, s, x, y)``; ``pairs = (si, prev)``: the source rows and every
    source point's tree row; ``lines (M, 3)`` in tree order, zero where unusable.
    """
    c, s, x, y = pose
    si, prev = pairs
    tp = tree[0]
    w = np.zeros(7)
    G[:, :] = 0.0
    w[0] = 1.0
    rr = 0.0
    for k in range(si.shape[0]):
        i = si[k]
        row = prev[i]
        px = src[i, 0] * c - src[i, 1] * s + x
        py = src[i, 0] * s + src[i, 1] * c + y
        nx, ny = lines[row, 0], lines[row, 1]
        w[1], w[2], w[3], w[4] = px, py, nx, ny
        w[5], w[6] = ny * px - nx * py, nx * px + ny * py - lines[row, 2]
        for a in range(7):
            for b in range(a, 7):
                G[a, b] += w[a] * w[b]
        dx, dy = px - tp[row, 0], py - tp[row, 1]
        rr += dx * dx + dy * dy
    return rr


#: how :func:`kd_iterate` stopped: the cap, too few pairs, a step it leaves to Python, converged
RAN_OUT, TOO_FEW, HAND_OVER, CONVERGED = 0, 1, 2, 3


@_compiled
def kd_iterate(src, pose, tree, lines, bufs, params):
    """The whole plain loop without a prior in one call: pairs (:func:`kd_pairs`), step, update, test.

    Every operation is the one :func:`lego_slam.icp.core._iterate_plain` does in
    Python, in the same order (:func:`~lego_slam.icp.steps.p2p_step_sums`,
    :func:`~lego_slam.icp.steps.p2l_system_gram`, ``_constrained``,
    :func:`~lego_slam.icp.steps.solve3_sym`), so the iterates are the same floats.  A
    point-to-line step the quick test cannot call well constrained, or a singular
    system, is handed back before it is taken (``HAND_OVER``): Python goes on from there.

    Parameters
    ----------
    pose : (3,) float — ``[x, y, yaw]``, updated in place
    bufs : ``(state, G, kept)`` — :func:`kd_pairs`'s state and Gram matrix, and
        ``kept = ((N,) int, (N,) int)`` that receive the pairs of the last step taken
        (source, target rows)
    params : (7,) float — ``[gate², max_iterations, min_points, eps_translation,
        eps_rotation, point_to_line (0/1), degeneracy threshold (0: no remapping)]``

    Returns
    -------
    (status, iterations, pairs of the last step taken, its shift, its |theta|)
    """
    gate2, cap, min_points, eps_t, eps_r, p2l, remap = params
    state, G, kept = bufs
    x, y, yaw = pose[0], pose[1], pose[2]
    status, done, kept_k, shift, turn = RAN_OUT, 0, 0, 0.0, 0.0
    for _ in range(int(cap)):
        c, s = np.cos(yaw), np.sin(yaw)
        k = kd_pairs(src, (c, s, x, y, gate2), tree, lines, state, G)
        if k < min_points:
            status = TOO_FEW
            break
        if p2l > 0:
            n = G[0, 0]
            c0, c1 = G[0, 1] / n, G[0, 2] / n
            rho2 = (G[1, 1] + G[2, 2]) / n - (c0 * c0 + c1 * c1)
            rho = np.sqrt(rho2) if rho2 > 0 else 0.0
            if rho == 0.0:
                rho = 1.0
            n00, n01, n11 = G[3, 3], G[3, 4], G[4, 4]
            n0u, n1u, uu = G[3, 5], G[4, 5], G[5, 5]
            n0r, n1r, ur = G[3, 6], G[4, 6], G[5, 6]
            a, b = n00, n01
            cc = n0u - c0 * n01 + c1 * n00
            e = n11
            f = n1u - c0 * n11 + c1 * n01
            i = uu - 2.0 * (c0 * n1u - c1 * n0u) + (c0 * c0 * n11 - 2.0 * c0 * c1 * n01 + c1 * c1 * n00)
            g0, g1, g2 = n0r, n1r, ur - c0 * n1r + c1 * n0r
            if remap > 0:
                ir = 1.0 / rho
                sc, sf, si_ = cc * ir, f * ir, (i * ir) * ir
                trace = a + e + si_
                det = a * (e * si_ - sf * sf) - b * (b * si_ - sc * sf) + sc * (b * sf - sc * e)
                if not (trace > 0 and det > remap * trace**3.0):
                    status = HAND_OVER
                    break
            A = e * i - f * f
            B = cc * f - b * i
            C = b * f - cc * e
            det3 = a * A + b * B + cc * C
            scale = max(abs(a), abs(e), abs(i), 1e-300)
            if abs(det3) <= 1e-9 * scale**3.0:
                status = HAND_OVER
                break
            E = a * i - cc * cc
            F = b * cc - a * f
            I_ = a * e - b * b
            dx = -(A * g0 + B * g1 + C * g2) / det3
            dy = -(B * g0 + E * g1 + F * g2) / det3
            theta = -(C * g0 + F * g1 + I_ * g2) / det3
            cs, sn = np.cos(theta), np.sin(theta)
            tx, ty = c0 + dx - (cs * c0 - sn * c1), c1 + dy - (sn * c0 + cs * c1)
            shift = np.hypot(dx, dy)
        else:
            mp0, mp1 = G[0, 1] / k, G[0, 2] / k
            mq0, mq1 = G[0, 3] / k, G[0, 4] / k
            xx, xy, yx, yy = G[1, 3], G[1, 4], G[2, 3], G[2, 4]
            dot = (xx - k * mp0 * mq0) + (yy - k * mp1 * mq1)
            cross = (xy - k * mp0 * mq1) - (yx - k * mp1 * mq0)
            theta = np.arctan2(cross, dot)
            cs, sn = np.cos(theta), np.sin(theta)
            tx, ty = mq0 - (cs * mp0 - sn * mp1), mq1 - (sn * mp0 + cs * mp1)
            shift = np.hypot(mq0 - mp0, mq1 - mp1)
        done += 1
        kept_k = k
        kept[0][:k] = state[1][:k]
        kept[1][:k] = state[2][:k]
        cs, sn = np.cos(theta), np.sin(theta)
        x, y = cs * x - sn * y + tx, sn * x + cs * y + ty
        yaw += theta
        turn = abs(theta)
        if shift < eps_t and turn < eps_r:
            status = CONVERGED
            break
    pose[0], pose[1], pose[2] = x, y, yaw
    return status, done, kept_k, shift, turn


class CompiledPairs:
    """:class:`lego_slam.icp.core._ArrayPairs` with numba: one compiled call per iteration, its own KD-tree of the target."""

    def __init__(self, target: ICPTarget, src: np.ndarray, cfg: ICPConfig) -> None:
        self.src = np.ascontiguousarray(src, dtype=float)
        tp, nodes, split, order = target.compiled_tree()
        self.tree = (tp, nodes, split)
        self.order = order
        self.target, self.cfg = target, cfg
        if cfg.method == "p2l":
            rows, usable = target.compiled_lines(cfg)
            self.lines = (rows, usable, order)
        else:
            self.lines = (np.zeros((0, 3)), np.ones(len(order), np.bool_), order)
        n, m = len(self.src), len(order) if cfg.correspondence == "unique" else 0
        self.state = (
            np.full(n, -1, np.int64),
            np.zeros(n, np.int64),
            np.zeros(n, np.int64),
            np.zeros(n),
            np.full(m, -1, np.int64),
        )
        self.gate2 = cfg.max_distance * cfg.max_distance
        self.G = np.zeros((7, 7))

    def pairs(self, c: float, s: float, x: float, y: float) -> tuple[np.ndarray, np.ndarray, list]:
        """As :meth:`_ArrayPairs.pairs` (source rows always given)."""
        k = kd_pairs(self.src, (c, s, x, y, self.gate2), self.tree, self.lines, self.state, self.G)
        return self.state[1][:k].copy(), self.state[2][:k].copy(), self.G.tolist()

    def iterate(self, pose: np.ndarray, params: np.ndarray) -> tuple[tuple, tuple | None]:
        """:func:`kd_iterate` on this source and target (``pose (3,)`` updated in place).

        Returns its ``(status, iterations, pairs, shift, |theta|)`` and the pairs of the
        last step taken (source rows, target rows; None when no step was taken).
        """
        n = len(self.src)
        kept = (np.empty(n, np.int64), np.empty(n, np.int64))
        out = kd_iterate(self.src, pose, self.tree, self.lines, (self.state, self.G, kept), params)
        k = int(out[2])
        return out, ((kept[0][:k], kept[1][:k]) if out[1] > 0 else None)

    def final(self, pose: tuple[float, float, float, float], matches) -> tuple[int, list, float]:
        """As :meth:`_ArrayPairs.final`; ``matches`` must be the last :meth:`pairs` (their tree rows are kept)."""
        c, s, x, y = pose
        si = self.pairs(c, s, x, y)[0] if matches is None else matches[0]
        rows, _ = self.target.compiled_lines(self.cfg)
        rr = kd_final(self.src, (c, s, x, y), (si, self.state[0]), self.tree, rows, self.G)
        return len(si), self.G.tolist(), rr
