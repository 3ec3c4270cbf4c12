"""The room seen by the simulated camera: walls, obstacles, floor and ceiling, and the markers on them.

Walls and obstacles are vertical surfaces from the floor to their height, so the
first surface along a ray depends only on the ray's azimuth and slope.
:class:`WallScene` intersects the edges once per azimuth (a 1-D table of the
nearest edges in half-pixel steps) and every pixel only looks its azimuth up
instead of testing every edge (the two are timed in ``docs/benchmarks/sim_camera.md``,
"Azimuth table against brute force").  The same table gives the depth test
that hides markers behind obstacles (:meth:`WallScene.occluded`).

Radiance is linear BGR (1 = white paper under the room light), float32.
"""

from __future__ import annotations

import math

import numpy as np

from .raster import BG_FACTOR, Canvas, Optics, Quad, marker_texture

_LIGHT = np.array([math.cos(0.7), math.sin(0.7)])  # dominant horizontal light direction in map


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
