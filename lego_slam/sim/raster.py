"""Rasterising helpers of the simulated camera (:mod:`lego_slam.sim.camera`).

* :class:`Optics` - the exact inverse of the plumb_bob lens model as a remap
  table from the distorted image to a slightly wider ideal pinhole *canvas*.
* :class:`Texture` / :class:`Quad` - planar textured rectangles (markers,
  calibration boards) warped into the canvas with ``cv2.warpPerspective``.

All radiance values are linear (1 = white paper under the room light), BGR, float32.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from lego_slam.core.errors import MarkerError

INK, PAPER = 0.04, 0.88  # albedo of printed black and of white paper
BG_FACTOR = 3  # walls, floor and ceiling are ray-cast every 3 output pixels (they vary slowly)


@dataclass(frozen=True)
class Optics:
    """Lens tables for one :class:`~lego_slam.sim.camera.CameraParams`.

    Attributes
    ----------
    s : int
        Supersampling factor.
    K : (3, 3) float
        Intrinsics of the pinhole canvas (focal ``s * f``), px.
    size : (int, int)
        Canvas ``(width, height)``, px.
    map_x, map_y : (s*H, s*W) float32
        Canvas coordinates sampled by each (supersampled) output pixel.
    vignette : (H, W) float32
    map_lo : (H/2, W/2, 2) float32
        Canvas coordinates of the half-resolution output grid (for the colour planes).
    bg_rays : (hb, wb, 3) float32
        Camera-frame rays (z = 1) of the coarse grid on which walls and floor are ray-cast
        (every ``BG_FACTOR`` output pixels).
    gamma_lut : (256,) uint8
        Square-root-encoded 8-bit value → value encoded with the camera's gamma.
    """

    s: int
    K: np.ndarray
    size: tuple[int, int]
    map_x: np.ndarray
    map_y: np.ndarray
    vignette: np.ndarray
    gamma_lut: np.ndarray
    map_lo: np.ndarray
    bg_rays: np.ndarray

    def rays(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Camera-frame rays ``(..., 3)`` (z = 1) through canvas pixels ``u, v``."""
        K = self.K
        return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)


@dataclass
class Canvas:
    """The ideal pinhole image before the lens: full-resolution luminance, low-resolution colour.

    Attributes
    ----------
    luma : (h, w) float32
        Linear luminance of the canvas (``Optics.size``).
    colour : (hc, wc, 3) float32
        Linear BGR at a lower resolution covering the same field (colour varies slowly; markers
        and boards are grey, see ``grey``).
    grey : (h, w) float32 or None
        Coverage of achromatic quads (printed paper), which take the luminance's grey in colour.
    """

    luma: np.ndarray
    colour: np.ndarray
    grey: np.ndarray | None = None

    @classmethod
    def from_colour(cls, colour: np.ndarray, size: tuple[int, int]) -> Canvas:
        """Canvas of ``size`` from a low-resolution linear BGR image (upsampled luminance)."""
        luma = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY)
        return cls(cv2.resize(luma, size, interpolation=cv2.INTER_LINEAR), colour)

    def colour_planes(self) -> np.ndarray:
        """Low-resolution linear BGR with the grey quads blended in."""
        if self.grey is None:
            return self.colour
        hc, wc = self.colour.shape[:2]
        a = cv2.resize(self.grey, (wc, hc), interpolation=cv2.INTER_AREA)[..., None]
        y = cv2.resize(self.luma, (wc, hc), interpolation=cv2.INTER_AREA)[..., None]
        return self.colour * (1.0 - a) + y * a


def undistort_normalized(u: np.ndarray, v: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Ideal normalised coordinates ``(..., 2)`` of distorted pixels ``u, v`` (plumb_bob, iterative).

    Fixed-point iteration to machine precision; the inverse of ``cv2.projectPoints``.
    """
    k1, k2, p1, p2, k3 = (float(c) for c in D)
    xd = (np.asarray(u, dtype=float) - K[0, 2]) / K[0, 0]
    yd = (np.asarray(v, dtype=float) - K[1, 2]) / K[1, 1]
    x, y = xd.copy(), yd.copy()
    for _ in range(100):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xn = (xd - 2.0 * p1 * x * y - p2 * (r2 + 2.0 * x * x)) / radial
        yn = (yd - p1 * (r2 + 2.0 * y * y) - 2.0 * p2 * x * y) / radial
        step = max(float(np.abs(xn - x).max(initial=0.0)), float(np.abs(yn - y).max(initial=0.0)))
        x, y = xn, yn
        if step < 1e-12:
            break
    return np.stack([x, y], -1)


def build_optics(params) -> Optics:
    """Remap tables, canvas intrinsics, vignetting and gamma table for ``params``."""
    s = int(params.supersample)
    W, H = int(params.width), int(params.height)
    # exact inverse at the pixel centres (and one pixel beyond), bilinear in between: the field is so
    # smooth that interpolating it errs by < 1e-4 px
    xy = undistort_normalized(
        *np.meshgrid(np.arange(-1.0, W + 1), np.arange(-1.0, H + 1)), params.K, params.D
    )
    if s > 1:
        a = (np.arange(W * s) + 0.5) / s - 0.5 + 1.0  # supersample positions, in grid index units
        b = (np.arange(H * s) + 0.5) / s - 0.5 + 1.0
        ia, ib = np.floor(a).astype(int), np.floor(b).astype(int)
        wa, wb = (a - ia)[None, :, None], (b - ib)[:, None, None]
        xy = (1 - wa) * xy[:, ia] + wa * xy[:, ia + 1]  # along u, then along v (separable)
        xy = (1 - wb) * xy[ib] + wb * xy[ib + 1]
    else:
        xy = xy[1:-1, 1:-1]
    fx, fy = s * params.fx, s * params.fy
    margin = 3.0
    cx = margin - fx * xy[..., 0].min()
    cy = margin - fy * xy[..., 1].min()
    w = int(math.ceil(fx * xy[..., 0].max() + cx + margin))
    h = int(math.ceil(fy * xy[..., 1].max() + cy + margin))
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    map_x = (fx * xy[..., 0] + cx).astype(np.float32)
    map_y = (fy * xy[..., 1] + cy).astype(np.float32)
    gu, gv = np.meshgrid(np.arange(W) - params.cx, np.arange(H) - params.cy)
    r2 = (gu**2 + gv**2) / float(params.cx**2 + params.cy**2)
    vignette = (1.0 - params.vignetting * r2).astype(np.float32)
    lut = np.round(255.0 * (np.arange(256) / 255.0) ** (2.0 / params.gamma)).astype(np.uint8)
    lo = (max(W // 2, 1), max(H // 2, 1))
    map_lo = np.dstack([cv2.resize(m, lo, interpolation=cv2.INTER_AREA) for m in (map_x, map_y)])
    f = BG_FACTOR * s
    bw, bh = -(-w // f), -(-h // f)
    u = (np.arange(bw) + 0.5) * (w / bw) - 0.5
    v = (np.arange(bh) + 0.5) * (h / bh) - 0.5
    uu, vv = np.meshgrid(u, v)
    bg_rays = np.stack([(uu - cx) / fx, (vv - cy) / fy, np.ones_like(uu)], -1).astype(np.float32)
    return Optics(s, K, (w, h), map_x, map_y, vignette, lut, map_lo, bg_rays)


def apply_blur(img: np.ndarray, blur) -> np.ndarray:
    """Defocus (Gaussian) then linear motion streak, both in px."""
    if blur.motion_length > 0.5:
        c = int(math.ceil(blur.motion_length / 2))
        n = 2 * c + 1
        kernel = np.zeros((n, n), np.float32)
        dx, dy = math.cos(blur.motion_angle), math.sin(blur.motion_angle)
        for t in np.linspace(-blur.motion_length / 2, blur.motion_length / 2, 4 * n):
            kernel[int(math.floor(c + t * dy + 0.5)), int(math.floor(c + t * dx + 0.5))] += 1.0
        rows, cols = np.nonzero(kernel.any(axis=1))[0], np.nonzero(kernel.any(axis=0))[0]
        kernel = kernel[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]  # a thin line: cheap to apply
        anchor = (c - int(cols[0]), c - int(rows[0]))
        img = cv2.filter2D(img, -1, kernel / kernel.sum(), anchor=anchor, borderType=cv2.BORDER_REPLICATE)
    if blur.defocus_sigma > 0.05:
        img = cv2.GaussianBlur(img, (0, 0), blur.defocus_sigma, borderType=cv2.BORDER_REPLICATE)
    return img


@dataclass(frozen=True)
class Texture:
    """Mip-mapped planar texture: ``levels[i]`` is ``(h, w, 2)`` float32 ``[albedo*alpha, alpha]``."""

    levels: tuple[np.ndarray, ...]

    def pick(self, width: float, height: float) -> np.ndarray:
        """Smallest level at least ``width`` × ``height`` pixels (else the largest)."""
        for lev in self.levels:
            if lev.shape[1] >= width and lev.shape[0] >= height:
                return lev
        return self.levels[-1]


def texture_from_levels(images: list[np.ndarray]) -> Texture:
    """Texture from uint8 grey images (0 = ink, 255 = paper), smallest first."""
    out = []
    for im in images:
        a = INK + (PAPER - INK) * (im.astype(np.float32) / 255.0)
        out.append(np.ascontiguousarray(np.stack([a, np.ones_like(a)], -1)))
    return Texture(tuple(out))


@functools.lru_cache(maxsize=512)
def marker_texture(dictionary: str | int, marker_id: int, quiet_cells: int = 1) -> Texture:
    """ArUco marker bitmap (``cv2.aruco.generateImageMarker``) with a white quiet zone, mip-mapped."""
    if isinstance(dictionary, str):
        name = dictionary if dictionary.startswith("DICT_") else f"DICT_{dictionary}"
        code = getattr(cv2.aruco, name.upper(), None)
        if code is None:
            raise MarkerError(f"marker {marker_id}: unknown ArUco dictionary {dictionary!r}")
    else:
        code = int(dictionary)
    d = cv2.aruco.getPredefinedDictionary(code)
    if not 0 <= int(marker_id) < d.bytesList.shape[0]:
        raise MarkerError(
            f"marker id {marker_id} outside dictionary {dictionary!r} (0..{d.bytesList.shape[0] - 1})"
        )
    cells = d.markerSize + 2
    levels = []
    for c in (1, 2, 4, 8, 16, 32):
        img = cv2.aruco.generateImageMarker(d, int(marker_id), cells * c, borderBits=1)
        levels.append(cv2.copyMakeBorder(img, *(4 * [quiet_cells * c]), cv2.BORDER_CONSTANT, value=255))
    return texture_from_levels(levels)


def marker_cells(dictionary: str | int) -> int:
    """Cells across the black square of a marker of ``dictionary`` (bits + 2 border cells)."""
    return marker_texture(dictionary, 0).levels[0].shape[1] - 2


@dataclass
class Quad:
    """A textured rectangle in the optical frame.

    ``tl, tr, bl`` : (3,) corners of the texture's top-left, top-right and
    bottom-left *outer* pixel corners, metres, optical frame.
    ``shade`` : irradiance multiplying the albedo; ``occlude`` : test against walls;
    ``grey`` : neutral in colour (else it keeps the colour of what lies under it, as paper
    taped to a painted wall roughly does in the room's light - and it is cheaper).
    """

    texture: Texture
    tl: np.ndarray
    tr: np.ndarray
    bl: np.ndarray
    shade: float = 1.0
    occlude: bool = True
    grey: bool = True

    @property
    def corners(self) -> np.ndarray:
        """``(4, 3)`` TL, TR, BR, BL."""
        return np.array([self.tl, self.tr, self.tr + self.bl - self.tl, self.bl])


def draw_quads(canvas: Canvas, quads: list[Quad], optics: Optics, scene=None) -> None:
    """Composite ``quads`` onto ``canvas`` in place, far to near.

    ``scene`` (a :class:`lego_slam.sim.wallscene.WallScene` or None) hides the
    pixels of quads with ``occlude`` that lie behind a wall or obstacle.
    """
    K = optics.K
    w, h = optics.size
    quads = sorted(quads, key=lambda q: -float(q.corners[:, 2].mean()))
    for q in quads:
        P = q.corners
        if P[:, 2].min() < 0.02:
            continue
        uv = (P @ K.T)[:, :2] / P[:, 2:3]
        x0, y0 = int(math.floor(uv[:, 0].min())) - 1, int(math.floor(uv[:, 1].min())) - 1
        x1, y1 = int(math.ceil(uv[:, 0].max())) + 2, int(math.ceil(uv[:, 1].max())) + 2
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if x1 <= x0 or y1 <= y0:
            continue
        eu_px = max(np.linalg.norm(uv[1] - uv[0]), np.linalg.norm(uv[2] - uv[3]))
        ev_px = max(np.linalg.norm(uv[3] - uv[0]), np.linalg.norm(uv[2] - uv[1]))
        tex = q.texture.pick(eu_px, ev_px)
        th, tw = tex.shape[:2]
        eu, ev = (q.tr - q.tl) / tw, (q.bl - q.tl) / th
        H = K @ np.column_stack([eu, ev, q.tl + 0.5 * eu + 0.5 * ev])
        H = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]]) @ H
        patch = cv2.warpPerspective(
            tex, H, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        val, alpha = patch[..., 0], patch[..., 1]
        if q.occlude and scene is not None:
            vv, uu = np.nonzero(alpha > 0)
            if len(uu) == 0:
                continue
            rays = optics.rays(uu + float(x0), vv + float(y0))
            normal = np.cross(q.tr - q.tl, q.bl - q.tl)
            hidden = scene.occluded(rays @ scene.R.T, float(normal @ q.tl) / (rays @ normal))
            alpha[vv[hidden], uu[hidden]] = 0.0
            val[vv[hidden], uu[hidden]] = 0.0
        region = canvas.luma[y0:y1, x0:x1]
        region *= 1.0 - alpha
        region += np.float32(q.shade) * val
        if q.grey:
            if canvas.grey is None:
                canvas.grey = np.zeros_like(canvas.luma)
            np.maximum(canvas.grey[y0:y1, x0:x1], alpha, out=canvas.grey[y0:y1, x0:x1])
