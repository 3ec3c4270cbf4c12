"""Sub-pixel marker corners from straight edge lines (the kit's default refinement).

OpenCV's ``CORNER_REFINE_SUBPIX`` runs ``cornerSubPix`` in a small window at
each corner of the black square.  On such an "L" corner (not a saddle) it
stops short of the true corner, a fraction of a pixel inside it (more on
gamma-encoded camera images); the marker then looks smaller and so farther
away, by centimetres at a few metres (``docs/benchmarks/aruco.md``).
Fitting lines to the four edges and intersecting them does not have that bias.

All markers and sides are processed at once (one ``cv2.remap`` per pass).
"""

from __future__ import annotations

import cv2
import numpy as np

SAMPLES = 24  # profiles per side, over its middle 70 %
TAPS = 17  # samples per profile, over ±1.5 reach
_PREV = np.array([3, 0, 1, 2])  # side i - 1 (cheaper than np.roll)
_NEXT = np.array([1, 2, 3, 0])


def refine_corners_lines(
    gray: np.ndarray, corners: np.ndarray, cells: int = 8, gamma: float = 1.0, limit: float = 0.4
) -> np.ndarray:
    """Refine marker corners by intersecting straight lines fitted to each side's edge.

    For every side, intensity profiles across the edge are sampled (bilinear)
    over its middle 70 %; on each profile the light-to-dark edge is located
    to sub-pixel precision (centroid of the gradient in a window re-centred
    until it settles; edges of inner white bits have the opposite sign and
    are ignored); a line is fitted (total least squares, once more without
    outlying points); each corner becomes the intersection of its two sides.
    A second pass samples around the first pass's lines where they moved by
    more than 0.4 of the profiles' reach.  A marker whose
    corners would move by more than ``limit`` cell keeps its previous corners.

    Parameters
    ----------
    gray : (H, W) uint8 image
    corners : (N, 4, 2) float pixels, TL, TR, BR, BL (clockwise in the image)
    cells : int
        Cells across a marker including its black border (``markerSize + 2``);
        the profiles stay within ±0.45 cell of the edge so inner bits never count.
    gamma : float
        Encoding gamma of ``gray``; intensities are linearised with it first
        (a blurred edge is symmetric in linear light, not after gamma encoding).
    limit : float
        Largest corner move accepted, cells.

    Returns
    -------
    (N, 4, 2) float32 refined corners.
    """
    quads = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    if len(quads) == 0:
        return np.zeros((0, 4, 2), np.float32)
    lut = (255.0 * (np.arange(256) / 255.0) ** float(gamma)).astype(np.float32)
    img = cv2.LUT(np.ascontiguousarray(gray, dtype=np.uint8), lut)
    sides = np.linalg.norm(quads[:, _NEXT] - quads, axis=2)  # (N, 4): side i from corner i to i+1
    # profiles across side i run along its neighbours: their length sets the cell size there
    reach = np.clip(0.3 * 0.5 * (sides[:, _PREV] + sides[:, _NEXT]) / cells, 0.75, 3.0)
    limit = float(limit) * sides.mean(axis=1) / cells
    active = sides.min(axis=1) >= 8
    current = quads.copy()
    for _ in range(2):
        if not active.any():
            break
        new, ok = _intersect(*_fit_lines(img, current[active], reach[active]))
        idx = np.flatnonzero(active)
        ok &= np.linalg.norm(new - quads[idx], axis=2).max(axis=1) <= limit[idx]
        moved = np.linalg.norm(new - current[idx], axis=2).max(axis=1)
        current[idx[ok]] = new[ok]
        # sample again around the new lines only where they moved far into the profiles' reach
        active[idx] = ok & (moved > 0.4 * reach[idx].min(axis=1))
    return current.astype(np.float32)


def _fit_lines(img: np.ndarray, quads: np.ndarray, reach: np.ndarray):
    """Lines ``(centre (M, 4, 2), direction (M, 4, 2))`` of the sides and a (M, 4) validity mask."""
    a = quads
    b = quads[:, _NEXT]
    length = np.linalg.norm(b - a, axis=2)
    d = (b - a) / length[..., None]
    normal = np.stack([-d[..., 1], d[..., 0]], axis=-1)  # points into the marker
    t = np.linspace(0.15, 0.85, SAMPLES)
    base = a[:, :, None, :] + (t[None, None, :] * length[..., None])[..., None] * d[:, :, None, :]
    u = np.linspace(-1.5, 1.5, TAPS)
    offs = reach[..., None] * u  # (M, 4, K)
    pts = base[:, :, :, None, :] + offs[:, :, None, :, None] * normal[:, :, None, None, :]
    flat = pts.reshape(-1, TAPS, 2).astype(np.float32)
    prof = cv2.remap(img, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    g = -np.diff(prof.reshape(pts.shape[:4]).astype(np.float64), axis=3)  # light -> dark is positive
    flip = g.sum(axis=(2, 3)) < 0  # inverted (white-on-black) markers
    g[flip] *= -1
    g = np.maximum(g, 0.0)
    x = 0.5 * (offs[..., 1:] + offs[..., :-1])  # (M, 4, K-1) positions of the differences
    step = reach * (u[1] - u[0])
    row_ok = g.max(axis=3) > 4.0 * step[..., None]  # a real edge: >= 4 grey levels per pixel
    xs = np.broadcast_to(x[:, :, None, :], g.shape)
    off = np.take_along_axis(xs, np.argmax(g, axis=3)[..., None], axis=3)[..., 0]
    for _ in range(3):
        w = g * (np.abs(xs - off[..., None]) <= reach[..., None, None])
        off = (w * xs).sum(axis=3) / np.maximum(w.sum(axis=3), 1e-9)
    edge = base + off[..., None] * normal[:, :, None, :]  # (M, 4, S, 2)
    keep = row_ok
    centre, direction = _tls(edge, keep)
    perp = np.stack([-direction[..., 1], direction[..., 0]], axis=-1)
    resid = np.abs(((edge - centre[:, :, None, :]) * perp[:, :, None, :]).sum(axis=3))
    spread = 1.25 * (resid * keep).sum(axis=2) / np.maximum(keep.sum(axis=2), 1)  # ~ sigma of the residuals
    keep2 = keep & (resid <= np.maximum(2.5 * spread, 0.1)[..., None])
    refit = keep2.sum(axis=2) >= 3
    c2, d2 = _tls(edge, keep2)
    centre = np.where(refit[..., None], c2, centre)
    direction = np.where(refit[..., None], d2, direction)
    return centre, direction, keep.sum(axis=2) >= 3


def _tls(points: np.ndarray, mask: np.ndarray):
    """Weighted total-least-squares lines through (M, 4, S, 2) points: centres and unit directions."""
    w = mask.astype(np.float64)
    n = np.maximum(w.sum(axis=2), 1e-9)
    c = (w[..., None] * points).sum(axis=2) / n[..., None]
    q = points - c[:, :, None, :]
    sxx = (w * q[..., 0] ** 2).sum(axis=2)
    syy = (w * q[..., 1] ** 2).sum(axis=2)
    sxy = (w * q[..., 0] * q[..., 1]).sum(axis=2)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of largest spread
    return c, np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def _intersect(centre: np.ndarray, direction: np.ndarray, valid: np.ndarray):
    """Corner i = side i-1 ∩ side i, for (M, 4) lines; returns (M, 4, 2) corners and (M,) success."""
    p1, d1 = centre[:, _PREV], direction[:, _PREV]
    p2, d2 = centre, direction
    det = d1[..., 0] * (-d2[..., 1]) - (-d2[..., 0]) * d1[..., 1]
    rhs = p2 - p1
    ok = np.abs(det) > 1e-6
    safe = np.where(ok, det, 1.0)
    s = (rhs[..., 0] * (-d2[..., 1]) - (-d2[..., 0]) * rhs[..., 1]) / safe
    corners = p1 + s[..., None] * d1
    return corners, valid.all(axis=1) & ok.all(axis=1) & np.isfinite(corners).all(axis=(1, 2))
