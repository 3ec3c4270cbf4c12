"""Sub-pixel marker corners from straight edge lines (the kit's default refinement).

OpenCV's ``CORNER_REFINE_SUBPIX`` runs ``cornerSubPix`` in a small window at
each corner of the black square.  On such an "L" corner (not a saddle) it
stops short of the true corner, about 0.2–0.4 px inside it; the marker then
looks smaller and so farther away — 1–4 cm at 2 m for a 12 cm marker.
Fitting lines to the four edges and intersecting them does not have that bias.
"""

from __future__ import annotations

import cv2
import numpy as np


def _side_line(gray: np.ndarray, a: np.ndarray, b: np.ndarray, reach: float) -> np.ndarray | None:
    """Sub-pixel edge points along side ``a → b``: a line ``(point, unit direction)`` or None."""
    length = float(np.hypot(*(b - a)))
    d = (b - a) / length
    normal = np.array([-d[1], d[0]])
    n = int(np.clip(length * 0.7, 4, 60))
    base = a + np.outer(np.linspace(0.15, 0.85, n) * length, d)  # keep away from the corners
    step = 0.25
    offs = np.arange(-1.5 * reach, 1.5 * reach + step / 2, step)
    pts = base[:, None, :] + offs[None, :, None] * normal
    prof = cv2.remap(gray, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32), cv2.INTER_LINEAR)
    # the normal points into the marker (corners run clockwise in the image): the printed edge
    # goes light -> dark along it; edges of inner white bits have the other sign and are ignored
    g = -np.diff(prof.astype(np.float64), axis=1)  # gradient between samples k and k+1
    if g.sum() < 0:  # an inverted (white-on-black) marker
        g = -g
    g = np.maximum(g, 0.0)
    x = offs[:-1] + step / 2
    ok = g.max(axis=1) > 4.0 * step  # a real edge: >= 4 grey levels per pixel
    if ok.sum() < 3:
        return None
    rows = np.flatnonzero(ok)
    g = g[rows]
    off = x[np.argmax(g, axis=1)]
    for _ in range(4):  # gradient centroid in a window re-centred on the last estimate
        w = g * (np.abs(x[None, :] - off[:, None]) <= reach)
        off = (w * x).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-9)
    edge = base[rows] + off[:, None] * normal
    keep = np.ones(len(edge), bool)
    for _ in range(2):  # total least squares, then again without the outlying edge points
        centre = edge[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(edge[keep] - centre)
        resid = np.abs((edge - centre) @ np.array([-vt[0, 1], vt[0, 0]]))
        mad = 1.4826 * np.median(resid[keep])
        new_keep = resid <= max(2.5 * mad, 0.1)
        if new_keep.sum() < 3 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return np.concatenate([centre, vt[0]])


def refine_corners_lines(
    gray: np.ndarray, corners: np.ndarray, cells: int = 8, gamma: float = 1.0
) -> np.ndarray:
    """Refine marker corners by intersecting straight lines fitted to each side's edge.

    For every side, intensity profiles across the edge are sampled (bilinear,
    quarter-pixel steps) over its middle 70 %, the gradient peak of each
    profile is located to sub-pixel precision (centroid of the gradient in a
    window that is re-centred until it settles), a line is fitted (total
    least squares), and each corner becomes the intersection of its two sides.  Unlike corner-window methods this has no inward bias on the
    outer corner of a black square, so the marker's apparent size — hence
    its distance — is right.  A second pass samples around the first pass's
    lines.  A marker whose corners would move by more than 0.4 cell keeps
    OpenCV's corners.

    Parameters
    ----------
    gray : (H, W) uint8 image
    corners : (N, 4, 2) float32 pixels, TL, TR, BR, BL
    gamma : float
        Encoding gamma of ``gray``; intensities are linearised with it first.
    cells : int
        Cells across a marker including its black border (``markerSize + 2``);
        the profiles stay within ±0.45 cell of the edge so inner bits never count.

    Returns
    -------
    (N, 4, 2) float32 refined corners.
    """
    out = np.array(corners, dtype=np.float32, copy=True)
    # back to linear light (a blurred edge is symmetric there, not after gamma encoding)
    lut = (255.0 * (np.arange(256) / 255.0) ** float(gamma)).astype(np.float32)
    img = cv2.LUT(np.ascontiguousarray(gray, dtype=np.uint8), lut)
    for m, quad in enumerate(np.asarray(corners, dtype=np.float64)):
        sides = np.hypot(*(np.roll(quad, -1, axis=0) - quad).T)  # side i runs from corner i to i+1
        if sides.min() < 8:
            continue
        # profiles across side i run along its neighbours: their length sets the cell size there
        across = 0.5 * (np.roll(sides, 1) + np.roll(sides, -1))
        reach = np.clip(0.3 * across / cells, 0.75, 3.0)
        limit = 0.4 * float(sides.mean()) / cells
        current = quad
        for _ in range(2):  # the second pass samples around the first pass's lines
            refined = _intersect_sides(img, current, reach)
            if refined is None or np.hypot(*(refined - quad).T).max() > limit:
                break
            current = refined
        out[m] = current
    return out


def _intersect_sides(img: np.ndarray, quad: np.ndarray, reach: np.ndarray) -> np.ndarray | None:
    lines = [_side_line(img, quad[i], quad[(i + 1) % 4], float(reach[i])) for i in range(4)]
    if any(line is None for line in lines):
        return None
    out = np.empty((4, 2))
    for i in range(4):  # corner i joins side i - 1 (ending there) and side i (starting there)
        p1, d1 = lines[i - 1][:2], lines[i - 1][2:]
        p2, d2 = lines[i][:2], lines[i][2:]
        A = np.column_stack([d1, -d2])
        if abs(np.linalg.det(A)) < 1e-6:
            return None
        s, _ = np.linalg.solve(A, p2 - p1)
        out[i] = p1 + s * d1
    return out
