"""Rasterising helpers of the simulated camera (:mod:`lego_slam.sim.camera`).

* :class:`Optics` - the exact inverse of the plumb_bob lens model as a remap
  table from the distorted image to a slightly wider ideal pinhole *canvas*.
* :class:`WallScene` - walls, floor and ceiling of a world ray-cast into the
  canvas, with a per-azimuth depth table used for occlusion tests.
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

from lego_slam.errors import MarkerError

INK, PAPER = 0.04, 0.88  # albedo of printed black and of white paper
BG_FACTOR = 3  # walls, floor and ceiling are ray-cast every 3 output pixels (they vary slowly)
_LIGHT = np.array([math.cos(0.7), math.sin(0.7)])  # dominant horizontal light direction in map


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


def _hash01(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Deterministic pseudo-random value in [0, 1) per integer pair (procedural textures)."""
    h = np.sin(i * 12.9898 + j * 78.233) * 43758.5453
    return h - np.floor(h)


def light_shade(normal_xy: np.ndarray, z: np.ndarray, wall_height: float) -> np.ndarray:
    """Irradiance of a vertical surface with horizontal unit normal ``normal_xy`` at height ``z``."""
    lam = np.abs(normal_xy @ _LIGHT)
    return (0.55 + 0.4 * lam) * (0.85 + 0.15 * np.clip(z / wall_height, 0.0, 1.0))


class WallScene:
    """Walls and obstacles of a world seen from one camera pose, ray-cast into the canvas.

    Every edge is a vertical surface from the floor to its height.  For each
    azimuth the ``layers`` nearest edges are kept, so a ray passing over a low
    obstacle goes on to the wall behind it.

    Parameters
    ----------
    segments : (M, 4) float
        ``[x0, y0, x1, y1]`` wall and obstacle edges, metres, ``map``.
    heights : (M,) float
        Height of each edge, metres; the ceiling is at the tallest.
    T_map_optical : (4, 4) float
    optics : Optics
    layers : int
        Edges kept per azimuth.
    """

    def __init__(self, segments: np.ndarray, heights: np.ndarray, T_map_optical: np.ndarray, optics: Optics,
                 layers: int = 4):  # fmt: skip
        self.seg = segments
        self.seg_h = np.append(np.broadcast_to(np.asarray(heights, dtype=float), (len(segments),)), 0.0)
        self.height = float(self.seg_h.max()) if len(segments) else 2.5
        self.layers = max(1, min(int(layers), len(segments)))
        self.R = T_map_optical[:3, :3]
        self.c = T_map_optical[:3, 3]
        self.opt = optics
        fwd = self.R[:2, 2]
        self.yaw = math.atan2(fwd[1], fwd[0]) if np.hypot(*fwd) > 1e-6 else 0.0
        d = optics.bg_rays @ self.R.T.astype(np.float32)
        az = self._azimuth(d)
        span = max(float(np.abs(az).max()), 0.05) + 0.05
        self.da = 0.5 / optics.K[0, 0]
        n = int(2 * span / self.da) + 2
        self.az0 = -span
        self.table_r, self.table_seg, self.table_s = self._cast(self.az0 + self.da * np.arange(n))
        self._bg_dirs = d
        e = segments[:, 2:] - segments[:, :2]
        nrm = np.stack([-e[:, 1], e[:, 0]], -1) / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), 1e-12)
        self._seg_light = np.append(0.55 + 0.4 * np.abs(nrm @ _LIGHT), 1.0)  # index M: "no edge"
        self._colours = np.vstack(
            [_PALETTE[np.arange(len(segments)) % len(_PALETTE)], _FLOOR, _CEILING, (0.5, 0.5, 0.5), _SKIRTING]
        ).astype(np.float32)

    def _azimuth(self, d: np.ndarray) -> np.ndarray:
        az = np.arctan2(d[..., 1], d[..., 0]) - self.yaw
        return (az + np.pi) % (2 * np.pi) - np.pi

    def _cast(self, az: np.ndarray):
        """Nearest ``layers`` edge hits per azimuth: horizontal distance, edge index, arc length along it.

        Shapes ``(n, layers)``; missing hits have distance ``inf`` and edge index ``M``.
        """
        n, m = len(az), len(self.seg)
        if m == 0:
            return np.full((n, 1), np.inf), np.zeros((n, 1), int), np.zeros((n, 1))
        ux, uy = np.cos(az + self.yaw)[:, None], np.sin(az + self.yaw)[:, None]
        ax, ay = self.seg[:, 0], self.seg[:, 1]
        ex, ey = self.seg[:, 2] - ax, self.seg[:, 3] - ay
        wx, wy = ax - self.c[0], ay - self.c[1]
        den = ux * ey - uy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * ey - wy * ex) / den
            sg = (wx * uy - wy * ux) / den
        ok = (np.abs(den) > 1e-12) & (t > 1e-6) & (sg >= 0.0) & (sg <= 1.0)
        t = np.where(ok, t, np.inf)
        L = self.layers
        k = np.argpartition(t, L - 1, axis=1)[:, :L] if L < m else np.broadcast_to(np.arange(m), (n, m))
        rows = np.arange(n)[:, None]
        order = np.argsort(t[rows, k], axis=1)
        k = k[rows, order]
        r = t[rows, k]
        along = sg[rows, k] * np.hypot(ex, ey)[k]
        k = np.where(np.isfinite(r), k, m)
        return r, k, np.where(np.isfinite(r), along, 0.0)

    def _index(self, d: np.ndarray):
        """Table row per map ray ``d (..., 3)`` and the ray's slope ``dz / horizontal``."""
        i = np.clip(
            np.rint((self._azimuth(d) - self.az0) / self.da).astype(np.int32), 0, len(self.table_r) - 1
        )
        rho = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-9)
        return i, d[..., 2] / rho, rho

    def _slopes(self):
        """Per table entry and layer: the slopes between which a ray meets the edge (floor to top)."""
        if not hasattr(self, "_lo"):
            with np.errstate(divide="ignore", invalid="ignore"):
                self._lo = np.where(np.isfinite(self.table_r), -self.c[2] / self.table_r, np.inf)
                self._hi = np.where(
                    np.isfinite(self.table_r),
                    (self.seg_h[self.table_seg] - self.c[2]) / self.table_r,
                    -np.inf,
                )
        return self._lo, self._hi

    def first_hit(self, d: np.ndarray):
        """First edge met by map rays ``d (..., 3)``: ray parameter, edge index (M: none), arc length, height z."""
        i, slope, rho = self._index(d)
        lo, hi = self._slopes()
        r = np.full(slope.shape, np.inf)
        k = np.full(slope.shape, len(self.seg), dtype=self.table_seg.dtype)
        along = np.zeros(slope.shape)
        todo = np.ones(slope.shape, bool)
        for layer in range(self.table_r.shape[1]):
            hit = todo & (slope >= lo[i, layer]) & (slope <= hi[i, layer])
            r[hit] = self.table_r[i[hit], layer]
            k[hit] = self.table_seg[i[hit], layer]
            along[hit] = self.table_s[i[hit], layer]
            todo &= ~hit
        t = r / rho
        return t, k, along, np.where(np.isfinite(t), self.c[2] + t * d[..., 2], 0.0)

    def occluded(self, d: np.ndarray, t_surface: np.ndarray) -> np.ndarray:
        """``(...,)`` bool: an edge hides the point at ray parameter ``t_surface`` along map rays ``d``."""
        i, slope, rho = self._index(d)
        lo, hi = self._slopes()
        r_pt = t_surface * rho
        limit = r_pt - 0.02 - 0.01 * r_pt
        block = np.zeros(slope.shape, bool)
        for layer in range(self.table_r.shape[1]):
            block |= (self.table_r[i, layer] < limit) & (slope >= lo[i, layer]) & (slope <= hi[i, layer])
        return block

    def background(self) -> Canvas:
        """Canvas of walls, obstacles, floor and ceiling (colour at half the canvas resolution)."""
        d = self._bg_dirs
        t_wall, k, along, z = self.first_hit(d)
        rho = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-9)
        dz = d[..., 2]
        cz = float(self.c[2])
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(dz < 0, -cz / dz, np.inf)
            t_ceil = np.where(dz > 0, (self.height - cz) / dz, np.inf)
        floor = t_floor < np.minimum(t_wall, t_ceil)
        ceil = t_ceil < np.minimum(t_wall, t_floor)
        wall = np.isfinite(t_wall) & ~floor & ~ceil
        # floor: staggered oak planks 0.9 m x 0.14 m, seams darker, slight fall-off with distance
        tf = np.where(floor, t_floor, 0.0)
        px, py = self.c[0] + tf * d[..., 0], self.c[1] + tf * d[..., 1]
        row = np.floor(py / 0.14)
        fxp = px / 0.9 + 0.37 * row
        col = np.floor(fxp)
        fy, fx = py / 0.14 - row, fxp - col
        # seams 5 mm wide, box-filtered over the pixel's footprint on the floor (no aliasing far away)
        dist = tf * rho
        foot = np.maximum(dist * dist * (BG_FACTOR / self.opt.K[0, 0]) / max(cz, 0.05), 0.005)
        gap = np.minimum(np.minimum(fy, 1 - fy) * 0.14, np.minimum(fx, 1 - fx) * 0.9)
        seam = (0.005 / foot) * np.clip(1.0 - gap / foot, 0.0, 1.0)
        tone = (0.75 + 0.35 * _hash01(row, col)) * (1.0 - 0.6 * seam) / (1.0 + 0.04 * dist**2)
        # walls and obstacles: painted, per-segment tint and light, skirting board, faint texture
        m = len(self.seg)
        zw = np.where(wall, z, 0.0)
        tex = (0.85 + 0.15 * np.clip(zw / self.height, 0.0, 1.0)) * (
            1.0 + 0.035 * np.sin(along * 17.0 + k) * np.sin(zw * 23.0)
        )
        intensity = np.where(wall, self._seg_light[k] * tex, np.where(floor, tone, 1.0)).astype(np.float32)
        k = np.minimum(k, max(m - 1, 0))
        cls = np.where(wall, np.where(zw < 0.07, m + 3, k), np.where(floor, m, np.where(ceil, m + 1, m + 2)))
        return Canvas.from_colour(self._colours[cls] * intensity[..., None], self.opt.size)


_FLOOR = np.array([0.18, 0.30, 0.42], np.float32)
_CEILING = np.array([0.80, 0.82, 0.82], np.float32)
_SKIRTING = np.array([0.30, 0.30, 0.32], np.float32)

_PALETTE = np.array(
    [(0.62, 0.66, 0.68), (0.55, 0.62, 0.66), (0.66, 0.66, 0.62), (0.50, 0.56, 0.60), (0.40, 0.45, 0.55)],
    np.float32,
)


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


def marker_quads(
    markers, T_optical_map: np.ndarray, optics: Optics, height: float, quiet_cells: int = 1
) -> list[Quad]:
    """Quads of the world markers (with quiet zones) that face the camera and may be in view.

    Markers behind the camera, facing away or whose centre is far outside the
    canvas are culled here in one vectorised pass; ``draw_quads`` clips the rest.
    """
    if not len(markers):
        return []
    T_map = np.stack([np.asarray(m.T_map_marker, dtype=float) for m in markers])
    T = T_optical_map @ T_map
    R, t = T[:, :3, :3], T[:, :3, 3]
    size = np.array([float(m.size) for m in markers])
    facing = np.einsum("ni,ni->n", R[:, :, 2], t) < 0.0
    front = t[:, 2] > 0.05
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (t @ optics.K.T)[:, :2] / t[:, 2:3]
    w, h = optics.size
    reach = 2.0 * size[:, None] * optics.K[0, 0] / np.maximum(t[:, 2:3], 1e-6)  # generous radius, px
    near = np.all((uv > -reach) & (uv < np.array([w, h]) + reach), axis=1)
    out = []
    for i in np.nonzero(facing & front & near)[0]:
        m = markers[i]
        tex = marker_texture(m.dictionary, int(m.id), quiet_cells)
        cells = tex.levels[0].shape[1] - 2 * quiet_cells
        half = 0.5 * size[i] * (cells + 2 * quiet_cells) / cells
        Ri, ti = R[i], t[i]
        n_map = T_map[i, :3, 2]
        nxy = n_map[:2] / max(np.hypot(*n_map[:2]), 1e-9)
        shade = float(light_shade(nxy, np.array(T_map[i, 2, 3]), height))
        tl, tr, bl = ti + Ri @ (-half, half, 0.0), ti + Ri @ (half, half, 0.0), ti + Ri @ (-half, -half, 0.0)
        out.append(Quad(tex, tl, tr, bl, shade=shade, grey=False))
    return out


def draw_quads(canvas: Canvas, quads: list[Quad], optics: Optics, scene: WallScene | None) -> None:
    """Composite ``quads`` onto ``canvas`` in place, far to near, with the wall depth test."""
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
