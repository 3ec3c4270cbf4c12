"""Sub-pixel marker corners from straight edge lines (the kit's default refinement).

OpenCV's ``CORNER_REFINE_SUBPIX`` runs ``cornerSubPix`` in a small window at
each corner of the black square.  On such an "L" corner (not a saddle) it
stops short of the true corner, a fraction of a pixel inside it (more on
gamma-encoded camera images); the marker then looks smaller and so farther
away, by centimetres at a few metres (``docs/benchmarks/aruco.md``).
Fitting lines to the four edges and intersecting them does not have that bias.

All markers and sides are processed at once (one ``cv2.remap`` per pass; where
numba is installed the arithmetic around it runs compiled, :mod:`.compiled`,
with the same corners to rounding), and
only the pixels the profiles can read, a box around each marker, are
linearised (:func:`_linear_image`).  Inside the module points and directions
are complex numbers ``x + iy`` (pixels), and the arrays of a pass are laid out
taps × samples × lines, so that every sum over taps or samples adds whole rows.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

SAMPLES = 24  # profiles per side, over its middle 70 %
TAPS = 17  # samples per profile, over ±1.5 reach
_PREV = np.array([3, 0, 1, 2])  # side i - 1 (cheaper than np.roll)
_NEXT = np.array([1, 2, 3, 0])
_T = np.linspace(0.15, 0.85, SAMPLES)  # where the profiles cross a side, fraction of its length
_U = np.linspace(-1.5, 1.5, TAPS)  # taps along a profile, units of its reach
_UMID = 0.5 * (_U[1:] + _U[:-1])  # positions of the differences of neighbouring taps
_DU = _U[1] - _U[0]
_UCOL = _UMID[:, None]
_MOMENTS = np.stack([np.ones_like(_UMID), _UMID])  # (2, K - 1): zeroth and first moments over the taps
_MARGIN = 2.0  # pixels a box of _linear_image() adds: bilinear reads floor(x) and floor(x) + 1
# compiled pass (.compiled.edge_lines): minimum edge gradient per pixel of reach, centroid half-window, iterations
_EDGE_CONFIG = np.array([4.0 * _DU, 1.0, 3.0])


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
    quads = np.ascontiguousarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    n = len(quads)
    if n == 0:
        return np.zeros((0, 4, 2), np.float32)
    z = quads.view(np.complex128)[..., 0]  # (N, 4) corners x + iy
    sides = np.abs(z[:, _NEXT] - z)  # (N, 4): side i from corner i to i+1
    # profiles across side i run along its neighbours: their length sets the cell size there
    reach = np.minimum(np.maximum(0.3 * 0.5 * (sides[:, _PREV] + sides[:, _NEXT]) / cells, 0.75), 3.0)
    limit = float(limit) * (np.add.reduce(sides, 1) / 4.0) / cells
    active = (np.minimum.reduce(sides, 1) >= 8) & np.isfinite(z).all(axis=1)
    current = z.copy()
    idx = active.nonzero()[0]
    corner_pass = _pass_function()
    if idx.size:
        # profiles reach 1.5 reach across a side; the second pass's sides lie within `limit` of these
        pad = 1.5 * np.maximum.reduce(reach[idx], 1) + limit[idx]
        img = _linear_image(np.asarray(gray, dtype=np.uint8), float(gamma), quads[idx], pad)
    for _ in range(2):
        if idx.size == 0:
            break
        new, ok = corner_pass(img, current[idx], reach[idx])
        ok &= np.maximum.reduce(np.abs(new - z[idx]), 1) <= limit[idx]
        moved = np.maximum.reduce(np.abs(new - current[idx]), 1)
        current[idx[ok]] = new[ok]
        # sample again around the new lines only where they moved far into the profiles' reach
        idx = idx[ok & (moved > 0.4 * np.minimum.reduce(reach[idx], 1))]
    return current.view(np.float64).reshape(n, 4, 2).astype(np.float32)


@functools.lru_cache(maxsize=8)
def _linear_lut(gamma: float) -> np.ndarray:
    """(256,) float32 table: encoded grey level -> linear light on the same 0..255 scale."""
    lut = (255.0 * (np.arange(256) / 255.0) ** gamma).astype(np.float32)
    lut.flags.writeable = False
    return lut


def _linear_image(gray: np.ndarray, gamma: float, quads: np.ndarray, pad: np.ndarray) -> np.ndarray:
    """``gray`` in linear light where the profiles of :func:`_fit_lines` can read it.

    Parameters
    ----------
    gray : (H, W) uint8 image
    gamma : float
        Encoding gamma of ``gray``.
    quads : (M, 4, 2) float
        Corners, pixels, of the markers the profiles will cross.
    pad : (M,) float
        How far, pixels, any profile point of each marker can lie from its quad's
        bounding box.

    Returns
    -------
    (H, W) float32
        ``255 (gray / 255) ** gamma`` inside each quad's bounding box grown by
        ``pad + _MARGIN`` (clipped to the image, never empty: a point outside the
        image reads its border, ``BORDER_REPLICATE``); the other pixels are left
        unset.  ``cv2.remap`` at those points reads only linearised pixels, so it
        gives what it gives on the fully linearised image.
    """
    h, w = gray.shape
    lut = _linear_lut(gamma)
    img = np.empty((h, w), np.float32)
    grow = (pad + _MARGIN)[:, None]
    lo = (np.minimum.reduce(quads, 1) - grow).tolist()
    hi = (np.maximum.reduce(quads, 1) + grow).tolist()
    for (x0, y0), (x1, y1) in zip(lo, hi):
        a, b = min(max(math.floor(x0), 0), w - 1), min(max(math.floor(y0), 0), h - 1)
        c, d = max(min(math.ceil(x1) + 1, w), a + 1), max(min(math.ceil(y1) + 1, h), b + 1)
        cv2.LUT(gray[b:d, a:c], lut, dst=img[b:d, a:c])
    return img


def _pass_function():
    """One pass of the fit: :func:`_corners_compiled` where numba is installed, else :func:`_corners`."""
    from . import compiled  # numba: slow to import, only the line refinement needs it

    return _corners if compiled.numba is None else _corners_compiled


def _corners(img: np.ndarray, quads: np.ndarray, reach: np.ndarray):
    """One pass, numpy: the (M, 4) complex corners where the edge lines of :func:`_fit_lines` meet, (M,) success."""
    return _intersect(*_fit_lines(img, quads, reach))


def _corners_compiled(img: np.ndarray, quads: np.ndarray, reach: np.ndarray):
    """:func:`_corners` with its arithmetic compiled (:mod:`.compiled`): the same corners, to rounding."""
    from . import compiled  # numba: slow to import, only the line refinement needs it

    xy = np.ascontiguousarray(quads).view(np.float64).reshape(-1, 4, 2)
    r = np.ascontiguousarray(reach, dtype=np.float64)
    maps = compiled.profile_maps(xy, r, _T, _U)
    prof = cv2.remap(img, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    lines, valid = compiled.edge_lines(prof.reshape(TAPS, SAMPLES, -1), xy, r, _T, _UMID, _EDGE_CONFIG)
    corners, ok = compiled.intersect(lines, valid)
    return corners.view(np.complex128)[..., 0], ok


def _fit_lines(img: np.ndarray, quads: np.ndarray, reach: np.ndarray):
    """One pass: the edge line of every side of ``quads`` (numpy; :func:`_corners_compiled` compiles it).

    Parameters
    ----------
    img : (H, W) float32
        The image in linear light (:func:`_linear_image`).
    quads : (M, 4) complex
        Corners ``x + iy``, pixels.
    reach : (M, 4) float
        Profile scale of each side, pixels (the profiles span ±1.5 reach).

    Returns
    -------
    centre, direction : (M, 4) complex
        A point of each side's line and its unit direction.
    valid : (M, 4) bool
        Sides with at least 3 edge points.
    """
    m = len(quads)
    a = quads.ravel()
    d = quads[:, _NEXT].ravel() - a
    length = np.abs(d)
    d /= length
    normal = 1j * d  # into the marker
    r = reach.ravel()
    base = a + (_T[:, None] * length) * d  # (S, L)
    maps = np.empty((TAPS, SAMPLES, 4 * m), np.complex64)  # x + iy: the float32 pairs cv2.remap takes
    np.add(base, (_U[:, None] * r)[:, None, :] * normal, out=maps, casting="same_kind")
    prof = cv2.remap(
        img,
        maps.view(np.float32).reshape(TAPS * SAMPLES, -1, 2),
        None,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).reshape(TAPS, SAMPLES, -1)
    g = np.subtract(prof[:-1], prof[1:], dtype=np.float64)  # (K - 1, S, L): light -> dark is positive
    # inverted (white-on-black) sides: the gradient summed over a profile is its first tap minus its last
    flip = np.add.reduce(np.subtract(prof[0], prof[-1], dtype=np.float64), 0) < 0
    if flip.any():
        g[:, :, flip] *= -1.0
    np.maximum(g, 0.0, out=g)
    keep = np.maximum.reduce(g, 0) > (4.0 * _DU) * r  # (S, L) a real edge: >= 4 grey levels per pixel
    edge = base + (r * _centroids(g)) * normal  # (S, L)
    n_keep = np.add.reduce(keep, 0)
    centre, direction, q = _tls(edge, keep, n_keep)
    resid = np.abs((q * direction.conj()).imag)
    spread = 1.25 * np.add.reduce(resid * keep, 0) / np.maximum(n_keep, 1)  # ~ sigma of the residuals
    keep &= resid <= np.maximum(2.5 * spread, 0.1)
    n_keep2 = np.add.reduce(keep, 0)
    c2, d2, _ = _tls(edge, keep, n_keep2)
    refit = n_keep2 >= 3
    centre = np.where(refit, c2, centre).reshape(m, 4)
    direction = np.where(refit, d2, direction).reshape(m, 4)
    return centre, direction, (n_keep >= 3).reshape(m, 4)


def _centroids(g: np.ndarray) -> np.ndarray:
    """Edge positions (S, L) along the profiles, units of reach, from their gradients ``g`` (K - 1, S, L) >= 0.

    Starting at the largest gradient, the centroid of the gradient within ±1
    reach of the current position, three times.
    """
    gf = g.reshape(len(_UMID), -1)
    v = _UMID[gf.argmax(axis=0)]
    for _ in range(3):
        s = _MOMENTS @ (gf * (np.abs(_UCOL - v) <= 1.0))  # (2, S L): weight, first moment
        v = s[1] / np.maximum(s[0], 1e-9)
    return v.reshape(g.shape[1:])


def _tls(points: np.ndarray, mask: np.ndarray, count: np.ndarray):
    """Total-least-squares lines through the (S, L) complex ``points`` where ``mask`` (S, L) bool.

    ``count`` (L,) is ``mask.sum(0)``.  Returns the (L,) complex centres and
    unit directions, and the (S, L) points relative to their line's centre.
    """
    c = np.add.reduce(mask * points, 0) / np.maximum(count, 1e-9)
    q = points - c
    m2 = np.add.reduce(mask * (q * q), 0)  # sxx - syy + 2i sxy
    return c, np.exp(0.5j * np.arctan2(m2.imag, m2.real)), q  # direction of largest spread


def _intersect(centre: np.ndarray, direction: np.ndarray, valid: np.ndarray):
    """Corner i = side i-1 ∩ side i, for (M, 4) complex lines; returns (M, 4) complex corners and (M,) success."""
    p1, d1 = centre[:, _PREV], direction[:, _PREV]
    det = (d1.conj() * direction).imag  # d1 x d2
    ok = np.abs(det) > 1e-6
    s = ((centre - p1).conj() * direction).imag / np.where(ok, det, 1.0)
    corners = p1 + s * d1
    good = valid & ok & np.isfinite(corners)
    return corners, np.logical_and.reduce(good, 1)
