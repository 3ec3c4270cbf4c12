"""Bresenham's line algorithm: which grid cells does a laser beam cross?

Two versions that give exactly the same cells:

:func:`bresenham`
    the textbook integer algorithm (Bresenham 1965, in the form usually taught:
    step along the major axis, keep an integer decision variable, step the
    minor axis when it becomes positive).  One line at a time, plain Python:
    read it to learn the idea.
:func:`bresenham_many`
    all beams of a scan at once with numpy.  It uses the closed form of the
    same integer recurrence (derived below), so it makes the same decision in
    every tie and yields the same cells, only without a Python loop.

Conventions (shared by both)
----------------------------
Cells are integer ``(x, y)`` pairs (in a grid: column, row).  A line includes
both end cells and lists its cells from ``(x0, y0)`` to ``(x1, y1)``.  Like
the textbook version, the algorithm always runs from the end with the smaller
major-axis coordinate, so a line and its reverse cover the same cells.

The closed form
---------------
For a shallow line (``|dy| < |dx|``) run from left to right with
``dx = x1 - x0 > 0`` and ``a = |dy|``, the textbook loop starts with
``D = 2a - dx``; at each column it steps ``y`` when ``D > 0`` (then
``D -= 2 dx``) and adds ``2a``.  By induction the minor coordinate after
``i`` steps is ``y0 + sign(dy) * ceil((2 i a - dx) / (2 dx))``: the exact
line rounded to the nearest cell, exact halves rounded towards ``y0``.  Steep
lines swap the roles of ``x`` and ``y``.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import MapError

#: above (cells in one call) x (longest line), ``bresenham_many`` switches to integer arithmetic
_FLOAT_EXACT_LIMIT = 1e10


def bresenham(x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """Cells on the line from cell ``(x0, y0)`` to cell ``(x1, y1)``, textbook version.

    Parameters
    ----------
    x0, y0, x1, y1 : int
        End cells (grid column and row, or any integer coordinates).

    Returns
    -------
    (K, 2) int64
        ``[x, y]`` of every cell, ``K = max(|x1 - x0|, |y1 - y0|) + 1``,
        ordered from ``(x0, y0)`` to ``(x1, y1)``.

    Examples
    --------
    >>> bresenham(0, 0, 5, 2).tolist()
    [[0, 0], [1, 0], [2, 1], [3, 1], [4, 2], [5, 2]]
    >>> bresenham(0, 0, 0, -2).tolist()
    [[0, 0], [0, -1], [0, -2]]
    """
    x0, y0, x1, y1 = int(x0), int(y0), int(x1), int(y1)
    steep = abs(y1 - y0) >= abs(x1 - x0)
    if steep:  # swap the roles of x and y: one cell per row instead of one per column
        x0, y0, x1, y1 = y0, x0, y1, x1
    if x0 > x1:  # run from the end with the smaller major-axis coordinate, then list from (x0, y0)
        cells = _plot_low(x1, y1, x0, y0)[::-1]
    else:
        cells = _plot_low(x0, y0, x1, y1)
    return np.ascontiguousarray(cells[:, ::-1] if steep else cells)


def _plot_low(x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """Shallow line, ``x0 <= x1`` and ``|y1 - y0| <= x1 - x0``: one cell per column."""
    dx = x1 - x0
    dy = y1 - y0
    step = 1
    if dy < 0:
        step, dy = -1, -dy
    decision = 2 * dy - dx
    y = y0
    cells = []
    for x in range(x0, x1 + 1):
        cells.append((x, y))
        if decision > 0:
            y += step
            decision -= 2 * dx
        decision += 2 * dy
    return np.array(cells, dtype=np.int64).reshape(-1, 2)


def bresenham_many(
    x0: np.ndarray | int,
    y0: np.ndarray | int,
    x1: np.ndarray,
    y1: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells of many lines at once (e.g. every beam of a scan), vectorised.

    Gives, line by line, exactly the cells and the order of :func:`bresenham`.

    Parameters
    ----------
    x0, y0 : int or (L,) int
        Start cells (one shared start, e.g. the laser's cell, or one per line).
    x1, y1 : (L,) int
        End cells.

    Returns
    -------
    x, y : (K,) int64
        Cells of all lines, concatenated line after line, each line ordered
        from its start to its end.
    line : (K,) int64
        Index of the line each cell belongs to (non-decreasing).

    Examples
    --------
    >>> x, y, line = bresenham_many(0, 0, np.array([5, 0]), np.array([2, -2]))
    >>> np.c_[line, x, y].tolist()
    [[0, 0, 0], [0, 1, 0], [0, 2, 1], [0, 3, 1], [0, 4, 2], [0, 5, 2], [1, 0, 0], [1, 0, -1], [1, 0, -2]]
    """
    x, y, line, _ = _trace(x0, y0, x1, y1)
    return x.astype(np.int64), y.astype(np.int64), line.astype(np.int64)


def _trace(x0, y0, x1, y1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bresenham_many` in int32, also returning the index of each line's last cell."""
    x1 = np.asarray(x1, dtype=np.int32).ravel()
    y1 = np.asarray(y1, dtype=np.int32).ravel()
    n_lines = x1.size
    if y1.size != n_lines:
        raise MapError(f"bresenham_many: {x1.size} end columns but {y1.size} end rows")
    x0 = np.broadcast_to(np.asarray(x0, dtype=np.int32), x1.shape).ravel()
    y0 = np.broadcast_to(np.asarray(y0, dtype=np.int32), x1.shape).ravel()
    # ---- per line: which axis is major, where the textbook loop starts, its direction
    dx = x1 - x0
    dy = y1 - y0
    adx = np.abs(dx)
    ady = np.abs(dy)
    shallow = ady < adx
    major = np.where(shallow, adx, ady)  # steps; the line has major + 1 cells
    minor = np.where(shallow, ady, adx)
    reverse = np.where(shallow, dx < 0, dy < 0)  # the loop runs from (x1, y1)
    sx = np.where(reverse, x1, x0)
    sy = np.where(reverse, y1, y0)
    minor_sign = np.where(shallow, np.sign(dy), np.sign(dx)) * np.where(reverse, -1, 1).astype(np.int32)
    counts = major + 1
    ends = np.cumsum(counts, dtype=np.int64) - 1
    first = ends - major
    # output index j = first + k; loop step i = k (forward) or major - k (reverse): i = c0 + dir * j
    direction = np.where(reverse, -1, 1).astype(np.int32)
    c0 = (np.where(reverse, major, 0) - direction * first).astype(np.int32)
    # Minor offset after i loop steps: ceil((2 i minor - major) / (2 major)) = floor((i a2 + b) / d)
    # with a2 = 2 minor, b = major - 1, d = 2 major.  Because d is even, (i a2 + b + 1/2) / d is never
    # an integer and lies at least 1 / (2 d) from one, so the float64 expression
    # floor(i * a2 / d + (b + 1/2) / d) gives exactly the same integer (rounding errors are ~1e-12).
    a2 = 2.0 * minor
    b = np.where(major > 0, major - 1, 0) + 0.5
    d = np.maximum(2.0 * major, 1.0)
    slope = a2 / d
    # as a function of the output index j: off = floor(p + q * j)
    p = c0 * slope + b / d
    q = direction * slope
    # x = x_start + xa * i + xb * off (and y alike): shallow lines step x with i, steep lines y
    xa = shallow.astype(np.int32)
    xb = np.where(shallow, 0, minor_sign).astype(np.int32)
    ya = 1 - xa
    yb = np.where(shallow, minor_sign, 0).astype(np.int32)
    # ---- per cell: every per-line quantity is expanded with np.repeat (cheaper than gathering)
    line = np.repeat(np.arange(n_lines, dtype=np.int32), counts)
    if line.size * (int(major.max(initial=0)) + 1) < _FLOAT_EXACT_LIMIT:
        # float64 rounding error here is < 1e-16 * 4 * line.size, far below the 1 / (4 major) margin
        jf = np.arange(line.size, dtype=np.float64)
        off = np.floor(np.repeat(p, counts) + np.repeat(q, counts) * jf).astype(np.int32)
    else:  # astronomically many cells: exact integer arithmetic instead
        i64 = np.repeat(c0.astype(np.int64), counts) + np.repeat(
            direction.astype(np.int64), counts
        ) * np.arange(line.size, dtype=np.int64)
        m64 = np.repeat(major.astype(np.int64), counts)
        off = (i64 * 2 * np.repeat(minor.astype(np.int64), counts) + np.maximum(m64 - 1, 0)) // np.maximum(
            2 * m64, 1
        )
        off = off.astype(np.int32)
    i = np.repeat(c0, counts) + np.repeat(direction, counts) * np.arange(line.size, dtype=np.int32)
    x = np.repeat(sx, counts) + np.repeat(xa, counts) * i + np.repeat(xb, counts) * off
    y = np.repeat(sy, counts) + np.repeat(ya, counts) * i + np.repeat(yb, counts) * off
    return x, y, line, ends
