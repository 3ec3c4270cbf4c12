"""Sub-pixel marker outlines from *every* black/white edge of a decoded marker.

Once a marker's id is decoded its whole bit pattern is known, so besides the
four outer sides every boundary between a black and a white cell is a known
straight segment of the marker plane.  :func:`refine_corners_edges` locates
each of them in the image (intensity profiles across the edge, in linear
light, sub-pixel centroid of the gradient), and fits the plane-to-image
homography that puts the model edges through the measured edge points (a
point-to-line least-squares fit, Huber-weighted against blur, JPEG ringing
and a neighbour's edge).  The four corners are the fitted homography applied
to the corners of the square.

Why bother: with the outer sides only, a small marker seen face-on from afar
has its tilt measured by corner shifts of a small fraction of a pixel (see
``docs/benchmarks/aruco.md``).  The inner edges add several times as many edge
points, spread over the marker, and their pixel phases differ, so errors that
depend on where an edge falls within a pixel (aliasing) average out instead
of adding up.

With a :class:`~lego_slam.camera.CameraModel` the fit is made in undistorted
normalised coordinates (lens distortion bends the edges); without one, in
pixels (fine for small markers near the image centre or rectified images).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from .dictionary import get_dictionary

JUNCTION = 0.25  # cells left unsampled next to a perpendicular boundary
TAPS = 15
UNIT_CORNERS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # TL, TR, BR, BL


@dataclass(frozen=True)
class EdgeFitConfig:
    """Settings of :func:`refine_corners_edges`.

    Attributes
    ----------
    gamma : float
        Encoding gamma of the image (intensities are linearised with it); 1.0 for linear images.
    passes : int
        Re-sampling passes of the edge profiles around the current fit.
    iterations : int
        Gauss–Newton steps per pass.
    inner_offsets : bool
        Give every straight run of inner edge a free offset across it, so that only its
        direction counts (the outer sides keep their positions): robust to edge-position
        errors that differ from edge to edge (printer dot gain, the simulator's
        quantisation of edges lying along the pixel grid), at the price of the information
        in the inner edges' positions.
    """

    gamma: float = 1.0
    passes: int = 2
    iterations: int = 1
    inner_offsets: bool = False


@dataclass(frozen=True)
class EdgeModel:
    """Edge sample points of one marker on its unit square (x right, y down, TL at the origin).

    Attributes
    ----------
    points : (S, 2) float
        Points on black/white boundaries, unit-square coordinates.
    normals : (S, 2) float
        Unit normals of those boundaries, towards the *lighter* side.
    cells : int
        Cells across the black square (bits + 2 border cells).
    run : (S,) int
        Index of the straight run of boundary (one edge, one polarity) each point lies on.
    inner : (S,) bool
        Points inside the black square (not on its four outer sides).
    """

    points: np.ndarray
    normals: np.ndarray
    cells: int
    run: np.ndarray | None = None
    inner: np.ndarray | None = None


def marker_grid(dictionary: str, marker_id: int) -> np.ndarray:
    """(cells + 2, cells + 2) float: the marker's cells (1 white, 0 black) inside a one-cell white margin."""
    d = get_dictionary(dictionary)
    cells = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, int(marker_id), cells, borderBits=1)
    return np.pad((img > 127).astype(float), 1, constant_values=1.0)


@functools.lru_cache(maxsize=2048)
def edge_model(dictionary: str, marker_id: int, per_cell: int = 4) -> EdgeModel:
    """Sample points on every black/white cell boundary of marker ``marker_id`` (outer sides included).

    Runs of boundary are sampled ``per_cell`` times per cell length; within
    ``JUNCTION`` of a cell where a perpendicular boundary meets (a corner of
    the black square, a checker junction) no sample is taken, since the other
    edge's blur would pull it.  The outer sides assume the usual white margin
    around the black border.

    Examples
    --------
    >>> m = edge_model("DICT_4X4_50", 0)
    >>> m.cells, m.points.shape[1], bool(np.all(np.abs(np.linalg.norm(m.normals, axis=1) - 1) < 1e-12))
    (6, 2, True)
    """
    g = marker_grid(dictionary, marker_id)  # (c + 2, c + 2)
    cells = g.shape[0] - 2
    pts, nrm, runs, inner, starts = [], [], [], [], []
    for transpose in (False, True):
        a = g.T if transpose else g
        # vertical boundaries x = j (between padded columns j and j + 1), rows y in [i, i + 1]
        diff = a[1:-1, :-1] != a[1:-1, 1:]  # (c, c + 1): [i, j]
        # a horizontal boundary touching the point (j, i): cells above/below differ left or right of it
        hor = a[:-1, :] != a[1:, :]  # (c + 1, c + 2): boundary y = i between rows, padded column
        for j in range(cells + 1):
            i = 0
            while i < cells:
                if not diff[i, j]:
                    i += 1
                    continue
                k = i
                while k + 1 < cells and diff[k + 1, j] and a[k + 2, j + 1] == a[i + 1, j + 1]:
                    k += 1
                y0, y1 = float(i), float(k + 1)
                if hor[i, j] or hor[i, j + 1]:
                    y0 += JUNCTION
                if hor[k + 1, j] or hor[k + 1, j + 1]:
                    y1 -= JUNCTION
                n = max(int(round((y1 - y0) * per_cell)), 1)
                ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
                sign = 1.0 if a[i + 1, j + 1] > a[i + 1, j] else -1.0
                for y in ys:
                    pts.append((y, j) if transpose else (j, y))
                    nrm.append((0.0, sign) if transpose else (sign, 0.0))
                    runs.append(len(starts))
                    inner.append(0 < j < cells)
                starts.append(len(pts))
                i = k + 1
    return EdgeModel(
        np.array(pts, float) / cells, np.array(nrm, float), cells, np.array(runs), np.array(inner)
    )


def refine_corners_edges(
    gray: np.ndarray,
    corners: np.ndarray,
    ids: np.ndarray,
    dictionary: str,
    *,
    camera=None,
    config: EdgeFitConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Corners of decoded markers from a homography fitted to all their black/white edges.

    Parameters
    ----------
    gray : (H, W) uint8 image
    corners : (N, 4, 2) float
        Starting corners, pixels, TL, TR, BR, BL (e.g. from :func:`refine_corners_lines`).
    ids : (N,) int
        Decoded ids (they give the bit pattern, hence the inner edges).
    dictionary : str
        Dictionary name, e.g. ``"DICT_4X4_100"``.
    camera : CameraModel or None
        Lens of ``gray``: the fit is made in undistorted coordinates.  None: in pixels.
    config : EdgeFitConfig, optional
        Gamma of ``gray``, passes and Gauss–Newton steps, free inner-edge offsets
        (default ``EdgeFitConfig()``: linear image, 2 passes of 1 step).

    Returns
    -------
    corners : (N, 4, 2) float32
        Refined corners; a marker whose fit failed (cells under 3 px, too few
        edges found, corners moving by more than half a cell) keeps its input corners.
    sigma : (N,) float
        Robust RMS of the edge residuals, pixels (NaN where the fit failed): the
        noise of one edge point, for weighting.
    """
    config = config or EdgeFitConfig()
    quads = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    ids = np.asarray(ids).ravel()
    n = len(quads)
    out = quads.astype(np.float32).copy()
    sigma = np.full(n, np.nan)
    if n == 0:
        return out, sigma
    cells = edge_model(dictionary, int(ids[0])).cells
    side_px = np.linalg.norm(np.roll(quads, -1, axis=1) - quads, axis=2)  # (N, 4)
    usable = side_px.min(axis=1) / cells >= 3.0
    # about one profile per pixel of edge (closer ones would share their pixels)
    per_cell = np.clip(np.round(side_px.mean(axis=1) / cells), 2, 8).astype(int)
    models = [edge_model(dictionary, int(i), int(k)) for i, k in zip(ids, per_cell)]
    if not usable.any():
        return out, sigma
    idx = np.flatnonzero(usable)
    lut = (255.0 * (np.arange(256) / 255.0) ** float(config.gamma)).astype(np.float32)
    img = cv2.LUT(np.ascontiguousarray(gray, dtype=np.uint8), lut)
    lens = _Lens(camera)
    counts = np.array([len(models[i].points) for i in idx])
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    P = np.concatenate([models[i].points for i in idx]) - 0.5  # centred unit square
    N = np.concatenate([models[i].normals for i in idx])
    nruns = np.array([models[i].run.max() + 1 for i in idx])
    run = np.concatenate(
        [models[i].run + o for i, o in zip(idx, np.concatenate([[0], np.cumsum(nruns)[:-1]]))]
    )
    inner = np.concatenate([models[i].inner for i in idx]) if config.inner_offsets else np.zeros(len(P), bool)
    owner = np.repeat(np.arange(len(idx)), counts)
    # conditioned homographies: centred unit square -> (x - centre) / scale in the fit's coordinates
    q0 = lens.to_plane(quads[idx].reshape(-1, 2)).reshape(-1, 4, 2)
    centre = q0.mean(axis=1)
    scale = np.linalg.norm(np.roll(q0, -1, axis=1) - q0, axis=2).mean(axis=1)
    Hc = _homographies(UNIT_CORNERS - 0.5, (q0 - centre[:, None]) / scale[:, None, None])
    px_per_unit = lens.pixels_per_unit(centre) * scale  # fit units -> pixels, per marker
    samples = _Samples(P, N, owner, start, run, inner, centre, scale, px_per_unit, cells)
    cell_px = side_px[idx].mean(axis=1) / cells
    ok = np.ones(len(idx), bool)
    res_sigma = np.full(len(idx), np.nan)
    for _ in range(config.passes):
        target, valid, weight = _measure(img, lens, Hc, samples)
        for _ in range(config.iterations):
            Hc, res_sigma = _gauss_newton(Hc, samples, target, valid, weight)
        enough = np.add.reduceat(valid.astype(int), start) >= 0.5 * counts
        ok &= enough
    unit = np.broadcast_to(UNIT_CORNERS - 0.5, (len(idx), 4, 2))
    fitted = lens.to_pixels(
        (_apply(Hc[:, None], unit) * scale[:, None, None] + centre[:, None]).reshape(-1, 2)
    )
    fitted = fitted.reshape(-1, 4, 2)
    moved = np.linalg.norm(fitted - quads[idx], axis=2).max(axis=1)
    ok &= np.isfinite(fitted).all(axis=(1, 2)) & (moved <= 0.5 * cell_px)
    out[idx[ok]] = fitted[ok]
    sigma[idx[ok]] = res_sigma[ok]
    return out, sigma


@dataclass(frozen=True)
class _Samples:
    """The edge samples of all the markers fitted at once: ``S`` samples of ``M`` markers.

    Attributes
    ----------
    points : (S, 2) float
        Model points on the centred unit square (:class:`EdgeModel` points − 0.5).
    normals : (S, 2) float
        Model normals, towards the lighter side.
    owner : (S,) int
        Marker (0..M-1) of each sample.
    start : (M,) int
        Index of each marker's first sample (for ``np.add.reduceat``).
    run : (S,) int
        Straight run of boundary of each sample, numbered over all markers.
    inner : (S,) bool
        Samples whose run has a free offset (``inner_offsets``).
    centre : (M, 2) float
        Conditioning of each marker's homography: the centre of its starting corners...
    scale : (M,) float
        ...and their mean side, in the fit's coordinates.
    px_per_unit : (M,) float
        Pixels per fit unit of each marker.
    cells : int
        Cells across the black square.
    """

    points: np.ndarray
    normals: np.ndarray
    owner: np.ndarray
    start: np.ndarray
    run: np.ndarray
    inner: np.ndarray
    centre: np.ndarray
    scale: np.ndarray
    px_per_unit: np.ndarray
    cells: int


class _Lens:
    """Pixels <-> the fit's coordinates: undistorted normalised (with a camera) or pixels."""

    def __init__(self, camera) -> None:
        self.camera = camera

    def to_plane(self, px: np.ndarray) -> np.ndarray:
        return px.copy() if self.camera is None else self.camera.normalize(px)

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        if self.camera is None:
            return xy.copy()
        pts = np.column_stack([xy, np.ones(len(xy))])
        return self.camera.project(pts)

    def jacobians(self, xy: np.ndarray, h: float = 1e-4) -> np.ndarray:
        """(M, 2, 2) derivatives of the pixels with respect to the fit's coordinates at ``xy`` (M, 2)."""
        if self.camera is None:
            return np.broadcast_to(np.eye(2), (len(xy), 2, 2))
        px = self.to_pixels(np.concatenate([xy, xy + [h, 0.0], xy + [0.0, h]])).reshape(3, -1, 2)
        return np.stack([px[1] - px[0], px[2] - px[0]], axis=-1) / h

    def pixels_per_unit(self, xy: np.ndarray) -> np.ndarray:
        if self.camera is None:
            return np.ones(len(xy))
        return np.full(len(xy), 0.5 * (self.camera.K[0, 0] + self.camera.K[1, 1]))


def _homographies(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(M, 3, 3) homographies (h33 = 1) taking the 4 points ``src`` (4, 2) to each ``dst`` (M, 4, 2)."""
    M = len(dst)
    A = np.zeros((M, 8, 8))
    b = np.zeros((M, 8))
    X, Y = src[:, 0], src[:, 1]
    for k in range(4):
        u, v = dst[:, k, 0], dst[:, k, 1]
        A[:, 2 * k, 0:3] = [X[k], Y[k], 1.0]
        A[:, 2 * k, 6] = -u * X[k]
        A[:, 2 * k, 7] = -u * Y[k]
        A[:, 2 * k + 1, 3:6] = [X[k], Y[k], 1.0]
        A[:, 2 * k + 1, 6] = -v * X[k]
        A[:, 2 * k + 1, 7] = -v * Y[k]
        b[:, 2 * k], b[:, 2 * k + 1] = u, v
    h = np.linalg.solve(A, b[..., None])[..., 0]
    return np.concatenate([h, np.ones((M, 1))], axis=1).reshape(M, 3, 3)


def _apply(H: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Homographies (..., 3, 3) applied to points (..., 2)."""
    w = H[..., 2, 0] * P[..., 0] + H[..., 2, 1] * P[..., 1] + H[..., 2, 2]
    u = (H[..., 0, 0] * P[..., 0] + H[..., 0, 1] * P[..., 1] + H[..., 0, 2]) / w
    v = (H[..., 1, 0] * P[..., 0] + H[..., 1, 1] * P[..., 1] + H[..., 1, 2]) / w
    return np.stack([u, v], axis=-1)


def _measure(img: np.ndarray, lens: _Lens, Hc: np.ndarray, samples: _Samples):
    """Edge points found across every model edge: (S, 2) targets in fit units, validity, weights.

    ``img`` is the linearised image, ``Hc`` (M, 3, 3) the current conditioned homographies.
    """
    P, N, owner, start = samples.points, samples.normals, samples.owner, samples.start
    centre, scale, cell_count = samples.centre, samples.scale, samples.cells
    H = Hc[owner]
    uv = _apply(H, P)
    xy = uv * scale[owner, None] + centre[owner]
    base = lens.to_pixels(xy)
    # directions: the homography's Jacobian (exact), then the lens's, taken once per marker at its
    # centre (it hardly turns over a marker's extent)
    w = H[:, 2, 0] * P[:, 0] + H[:, 2, 1] * P[:, 1] + 1.0
    dX = (H[:, :2, 0] - uv * H[:, 2, 0][:, None]) / w[:, None]
    dY = (H[:, :2, 1] - uv * H[:, 2, 1][:, None]) / w[:, None]
    L = lens.jacobians(centre)[owner] * scale[owner, None, None]  # (S, 2, 2): fit units -> pixels
    along = np.einsum("sij,sj->si", L, dX * -N[:, 1:2] + dY * N[:, 0:1])
    across = np.einsum("sij,sj->si", L, dX * N[:, 0:1] + dY * N[:, 1:2])  # one unit towards the light
    tangent = along / np.linalg.norm(along, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    normal *= np.sign((across * normal).sum(axis=1))[:, None]  # towards the lighter side
    local = (across * normal).sum(axis=1) / cell_count  # one cell across the edge, px
    reach = np.clip(0.42 * local, 1.0, 6.0)  # +- reach stays within the cell on both sides
    u = np.linspace(-1.0, 1.0, TAPS)
    offs = reach[:, None] * u  # (S, TAPS)
    grid = (base[:, None, :] + offs[..., None] * normal[:, None, :]).astype(np.float32)
    prof = cv2.remap(img, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    g = np.maximum(np.diff(prof.astype(np.float64), axis=1), 0.0)  # dark -> light along the normal
    x = 0.5 * (offs[:, 1:] + offs[:, :-1])
    half = 0.6 * reach
    off = x[np.arange(len(x)), np.argmax(g, axis=1)]
    for _ in range(3):
        w = g * (np.abs(x - off[:, None]) <= half[:, None])
        off = (w * x).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-9)
    contrast = (g * (np.abs(x - off[:, None]) <= half[:, None])).sum(axis=1)
    counts = np.diff(np.append(start, len(P)))
    med = np.maximum(np.repeat(np.add.reduceat(contrast, start) / counts, counts), 1e-6)  # typical contrast
    valid = (contrast > 0.4 * med) & (np.abs(off) < reach - 0.5 * half) & (local >= 2.5)
    weight = np.clip(contrast / med, 0.0, 1.5) ** 2 * valid
    found = base + off[:, None] * normal
    target = (lens.to_plane(found) - centre[owner]) / scale[owner, None]
    return target, valid, weight


def _centre_runs(values, run, inner, W):
    """``values`` (S,) or (S, k) minus their W-weighted mean over each run, on inner samples only."""
    n = run.max() + 1
    wsum = np.maximum(np.bincount(run, weights=W, minlength=n), 1e-12)
    v = values if values.ndim == 2 else values[:, None]
    mean = np.stack([np.bincount(run, weights=W * v[:, k], minlength=n) for k in range(v.shape[1])], axis=1)
    out = v - np.where(inner[:, None], (mean / wsum[:, None])[run], 0.0)
    return out if values.ndim == 2 else out[:, 0]


def _gauss_newton(
    Hc: np.ndarray, samples: _Samples, target: np.ndarray, valid: np.ndarray, weight: np.ndarray
):
    """One Huber-weighted Gauss–Newton step of the point-to-line fit; returns Hc and residual sigma (px).

    ``target``, ``valid``, ``weight`` (S, ...) are what :func:`_measure` found.
    """
    P, N, owner, start = samples.points, samples.normals, samples.owner, samples.start
    px_per_unit, run, inner = samples.px_per_unit, samples.run, samples.inner
    H = Hc[owner]
    X, Y = P[:, 0], P[:, 1]
    w = H[:, 2, 0] * X + H[:, 2, 1] * Y + 1.0
    uv = _apply(H, P)
    # the model edge's normal in the fit's coordinates: the homography's Jacobian applied to the
    # edge direction (-N_y, N_x); d(u, v)/dX = (H[:, 0] - (u, v) H[2, 0]) / w, and likewise for Y
    dX = (H[:, :2, 0] - uv * H[:, 2, 0][:, None]) / w[:, None]
    dY = (H[:, :2, 1] - uv * H[:, 2, 1][:, None]) / w[:, None]
    t = dX * -N[:, 1:2] + dY * N[:, 0:1]
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    r = ((uv - target) * nrm).sum(axis=1)
    if inner.any():  # inner runs: only their direction counts, their offset is a free parameter
        r = _centre_runs(r, run, inner, weight * valid)
    ru = r * px_per_unit[owner]
    # robust scale per marker (1.25 x the mean absolute residual, at least 0.02 px), Huber weights at 1.5 sigma
    n_valid = np.maximum(np.add.reduceat(valid.astype(float), start), 1.0)
    s = np.maximum(1.25 * np.add.reduceat(np.abs(ru) * valid, start) / n_valid, 0.02)
    k = 1.5 * s[owner]
    huber = np.where(np.abs(ru) <= k, 1.0, k / np.maximum(np.abs(ru), 1e-12))
    W = weight * huber * valid
    J = np.zeros((len(P), 8))
    nu, nv = nrm[:, 0] / w, nrm[:, 1] / w
    J[:, 0], J[:, 1], J[:, 2] = nu * X, nu * Y, nu
    J[:, 3], J[:, 4], J[:, 5] = nv * X, nv * Y, nv
    corr = -(nu * uv[:, 0] + nv * uv[:, 1])
    J[:, 6], J[:, 7] = corr * X, corr * Y
    if inner.any():
        J = _centre_runs(J, run, inner, W)
        r = _centre_runs(r, run, inner, W)
    JW = J * W[:, None]
    A = np.add.reduceat(JW[:, :, None] * J[:, None, :], start, axis=0)
    b = np.add.reduceat(JW * r[:, None], start, axis=0)
    A += 1e-9 * np.eye(8)
    delta = np.linalg.solve(A, -b[..., None])[..., 0]
    h = Hc.reshape(-1, 9)[:, :8] + delta
    Hn = np.concatenate([h, np.ones((len(h), 1))], axis=1).reshape(-1, 3, 3)
    wsum = np.add.reduceat(W, start)
    rms = np.sqrt(np.add.reduceat(W * ru**2, start) / np.maximum(wsum, 1e-12))
    return Hn, rms
