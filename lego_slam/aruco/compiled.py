"""One pass of the edge-line fit of :mod:`.refine`, compiled with numba where it is installed.

:func:`lego_slam.aruco.refine.refine_corners_lines` fits, in each pass, a line
to the edge of every side of every marker: profiles across the side are
sampled (``cv2.remap``), the light-to-dark edge is located on each profile and
a total-least-squares line is fitted.  The numpy version,
:func:`lego_slam.aruco.refine._fit_lines`, spends most of its time in many
small array operations; here the same arithmetic runs as two compiled loops,
:func:`profile_maps` before the ``cv2.remap`` and :func:`edge_lines` after it,
in the same order of operations (sums over samples run sample by sample, like
numpy's), so the lines agree with the numpy version's to rounding.  Without
numba the functions run as plain Python (slow: tests only) and
:mod:`.refine` uses its numpy version instead.  Importing this module imports
numba (about half a second), so :mod:`.refine` imports it on first use.

Layout as in :mod:`.refine`: ``L = 4 M`` lines (side ``i`` of marker ``m`` is
line ``4 m + i``, from corner ``i`` to corner ``i + 1``), ``S`` profiles per
line, ``K`` taps per profile, arrays taps × samples × lines; points are
``(x, y)`` pixels.
"""

from __future__ import annotations

import math

import numpy as np

try:  # optional: compiled loops, same lines as the numpy version
    import numba
except ImportError:
    numba = None

__all__ = ["edge_lines", "numba", "profile_maps"]


def _compiled(fn):
    """``fn`` compiled by numba where it is installed (cached on disk), else ``fn`` itself.

    numba's numpy error model: a division by zero gives inf or NaN, as in numpy, instead of raising.
    """
    return fn if numba is None else numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@_compiled
def _side(quads, line):
    """Start ``(ax, ay)``, unit direction ``(dx, dy)`` and length of line ``line`` of ``quads`` (M, 4, 2)."""
    m, i = line // 4, line % 4
    j = (i + 1) % 4
    ax, ay = quads[m, i, 0], quads[m, i, 1]
    dx, dy = quads[m, j, 0] - ax, quads[m, j, 1] - ay
    length = math.hypot(dx, dy)
    scale = 1.0 / length  # numpy's complex division by a real: times its inverse
    return ax, ay, dx * scale, dy * scale, length


@_compiled
def profile_maps(quads, reach, t, u):
    """Where the profiles read the image: the ``cv2.remap`` map of one pass.

    Parameters
    ----------
    quads : (M, 4, 2) float64
        Corners, pixels, TL, TR, BR, BL.
    reach : (M, 4) float64
        Profile scale of each side, pixels.
    t : (S,) float64
        Where the profiles cross a side, fraction of its length.
    u : (K,) float64
        Taps along a profile, units of its reach (positive into the marker).

    Returns
    -------
    (K S, L, 2) float32
        Tap ``k`` of profile ``s`` of line ``l`` at row ``k S + s``, column ``l``.
    """
    n_lines = 4 * quads.shape[0]
    n_s, n_k = t.shape[0], u.shape[0]
    maps = np.empty((n_k * n_s, n_lines, 2), np.float32)
    for line in range(n_lines):
        ax, ay, dx, dy, length = _side(quads, line)
        nx, ny = -dy, dx  # normal 1j * d, into the marker
        r = reach[line // 4, line % 4]
        for s in range(n_s):
            w = t[s] * length
            bx, by = ax + w * dx, ay + w * dy
            for k in range(n_k):
                o = u[k] * r
                maps[k * n_s + s, line, 0] = bx + o * nx
                maps[k * n_s + s, line, 1] = by + o * ny
    return maps


@_compiled
def _tls(ex, ey, keep, count):
    """Total-least-squares line through the points ``(ex, ey)`` (S,) where ``keep`` (``count`` of them).

    Returns its centre ``(cx, cy)`` and unit direction ``(ux, uy)`` (of largest spread).
    """
    n_s = ex.shape[0]
    cx, cy = 0.0, 0.0
    for s in range(n_s):
        if keep[s]:
            cx += ex[s]
            cy += ey[s]
    scale = 1.0 / max(float(count), 1e-9)  # as numpy divides a complex by a real
    cx, cy = cx * scale, cy * scale
    mxx, mxy = 0.0, 0.0  # sum over the points of (q * q) = (qx² - qy², 2 qx qy)
    for s in range(n_s):
        if keep[s]:
            qx, qy = ex[s] - cx, ey[s] - cy
            mxx += qx * qx - qy * qy
            mxy += qx * qy + qy * qx
    half = 0.5 * math.atan2(mxy, mxx)
    return cx, cy, math.cos(half), math.sin(half)


@_compiled
def edge_lines(prof, quads, reach, t, u_mid, config):
    """The edge line of every side from its profiles (the pass after :func:`profile_maps`).

    Parameters
    ----------
    prof : (K, S, L) float32
        The linearised image at the taps of :func:`profile_maps`.
    quads, reach, t
        As given to :func:`profile_maps`.
    u_mid : (K - 1,) float64
        Positions of the differences of neighbouring taps, units of reach.
    config : (3,) float64
        Minimum gradient of an edge per unit of reach and pixel of reach (``4 du``),
        centroid half-window (units of reach), centroid iterations.

    Returns
    -------
    lines : (M, 4, 4) float64
        ``(centre x, centre y, direction x, direction y)`` of each side's line.
    valid : (M, 4) bool
        Sides with at least 3 edge points.
    """
    n_k, n_s, n_lines = prof.shape
    n_g = n_k - 1
    threshold, window, n_iter = config[0], config[1], int(config[2])
    lines = np.zeros((n_lines // 4, 4, 4))
    valid = np.zeros((n_lines // 4, 4), np.bool_)
    g = np.empty(n_g)
    ex, ey = np.empty(n_s), np.empty(n_s)
    keep = np.empty(n_s, np.bool_)
    resid = np.empty(n_s)
    for line in range(n_lines):
        ax, ay, dx, dy, length = _side(quads, line)
        nx, ny = -dy, dx
        r = reach[line // 4, line % 4]
        # inverted (white-on-black) side: the gradient summed over a profile is its first tap minus its last
        total = 0.0
        for s in range(n_s):
            total += np.float64(prof[0, s, line]) - np.float64(prof[n_k - 1, s, line])
        sign = -1.0 if total < 0 else 1.0
        n_keep = 0
        for s in range(n_s):
            best, arg = -1.0, 0
            for k in range(n_g):
                gk = max(sign * (np.float64(prof[k, s, line]) - np.float64(prof[k + 1, s, line])), 0.0)
                g[k] = gk
                if gk > best:
                    best, arg = gk, k
            keep[s] = best > threshold * r  # a real edge
            n_keep += keep[s]
            # centroid of the gradient within ±window of the current position, from the largest gradient
            v = u_mid[arg]
            for _ in range(n_iter):
                s0, s1 = 0.0, 0.0
                for k in range(n_g):
                    if abs(u_mid[k] - v) <= window:
                        s0 += g[k]
                        s1 += u_mid[k] * g[k]
                v = s1 / max(s0, 1e-9)
            w, o = t[s] * length, r * v
            ex[s] = (ax + w * dx) + o * nx
            ey[s] = (ay + w * dy) + o * ny
        cx, cy, ux, uy = _tls(ex, ey, keep, n_keep)
        spread = 0.0
        for s in range(n_s):
            resid[s] = abs((ex[s] - cx) * -uy + (ey[s] - cy) * ux)
            if keep[s]:
                spread += resid[s]
        spread = 1.25 * spread / max(n_keep, 1)  # ~ sigma of the residuals
        n_keep2 = 0
        for s in range(n_s):
            keep[s] = keep[s] and resid[s] <= max(2.5 * spread, 0.1)
            n_keep2 += keep[s]
        if n_keep2 >= 3:
            cx, cy, ux, uy = _tls(ex, ey, keep, n_keep2)
        m, i = line // 4, line % 4
        lines[m, i, 0], lines[m, i, 1], lines[m, i, 2], lines[m, i, 3] = cx, cy, ux, uy
        valid[m, i] = n_keep >= 3
    return lines, valid


@_compiled
def intersect(lines, valid):
    """Corner ``i`` of each marker: the intersection of its side ``i - 1`` with side ``i``.

    Parameters
    ----------
    lines : (M, 4, 4) float64
        The sides' lines from :func:`edge_lines`.
    valid : (M, 4) bool
        Their validity.

    Returns
    -------
    corners : (M, 4, 2) float64
        Pixels.
    ok : (M,) bool
        Markers whose four sides are valid, no two neighbours parallel and every corner finite.
    """
    n = lines.shape[0]
    corners = np.empty((n, 4, 2))
    ok = np.ones(n, np.bool_)
    for m in range(n):
        for i in range(4):
            h = (i + 3) % 4
            px, py, ax, ay = lines[m, h, 0], lines[m, h, 1], lines[m, h, 2], lines[m, h, 3]
            cx, cy, bx, by = lines[m, i, 0], lines[m, i, 1], lines[m, i, 2], lines[m, i, 3]
            det = ax * by + -ay * bx  # a x b, as numpy's (conj(a) b).imag
            parallel = not abs(det) > 1e-6
            s = ((cx - px) * by + -(cy - py) * bx) / (1.0 if parallel else det)
            x, y = px + s * ax, py + s * ay
            corners[m, i, 0], corners[m, i, 1] = x, y
            if parallel or not valid[m, i] or not (np.isfinite(x) and np.isfinite(y)):
                ok[m] = False
    return corners, ok
