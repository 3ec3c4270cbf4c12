"""The true map of a simulated world, on the same grid as an estimated map.

Rules (a choice, documented here and used by :mod:`~lego_slam.grid.metrics`):

- **occupied**: every cell a wall or obstacle edge passes through or touches
  (the exact "supercover" of each segment, not just a Bresenham line between
  its end cells; a wall exactly on a grid line marks both neighbouring cells);
- **free**: the cells connected (4-neighbourhood, not crossing an occupied
  cell) to the seed — the robot's start position — i.e. the room the robot
  can see into; obstacle interiors and the outside of the room are not free;
- **unknown** (−1): everything else.

If the seed region reaches the edge of the grid the world is not closed
around the seed; the free region is then clipped to the world's bounding box.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import MapError
from .bresenham import _trace
from .grid import FREE, OCCUPIED, UNKNOWN, GridSpec


def segment_cells(segments: np.ndarray, spec: GridSpec) -> np.ndarray:
    """Cells (K, 2) ``[col, row]`` crossed by line segments (M, 4) ``[x0, y0, x1, y1]`` (metres).

    Each segment is cut at every grid line it crosses; the midpoint of every
    piece names one crossed cell.  Cells are closed squares: a segment that runs
    exactly along a grid line belongs to the cells on both sides of it.
    """
    seg = np.asarray(segments, dtype=float).reshape(-1, 4)
    out = []
    for x0, y0, x1, y1 in seg:
        g0 = spec.world_to_grid(np.array([x0, y0]))
        g1 = spec.world_to_grid(np.array([x1, y1]))
        d = g1 - g0
        ts = [np.array([0.0, 1.0])]
        for axis in (0, 1):
            if d[axis] != 0.0:
                lo, hi = sorted((g0[axis], g1[axis]))
                k = np.arange(np.ceil(lo), np.floor(hi) + 1)
                ts.append((k - g0[axis]) / d[axis])
        t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
        mid = (t[:-1] + t[1:]) / 2 if t.size > 1 else t
        pts = g0 + mid[:, None] * d
        base = np.floor(pts).astype(np.int64)
        out.append(base)
        # a piece lying exactly on a grid line touches the cells on both sides of it
        on_line = np.abs(pts - np.rint(pts)) < 1e-9
        for axis in (0, 1):
            if on_line[:, axis].any():
                other = base[on_line[:, axis]].copy()
                other[:, axis] -= 1
                out.append(other)
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    cells = np.unique(np.vstack(out), axis=0)
    return cells[spec.inside(cells)]


def rasterize_segments(
    segments: np.ndarray,
    spec: GridSpec,
    seed: tuple[float, float] | np.ndarray | None = None,
    bounds: tuple[float, float, float, float] | None = None,
) -> np.ndarray:
    """Ground-truth occupancy (H, W) int8 (−1/0/100) of line segments (M, 4), see the module rules.

    Parameters
    ----------
    segments : (M, 4) float
        ``[x0, y0, x1, y1]`` in the grid's frame, metres.
    spec : GridSpec
    seed : (2,) float, optional
        A point inside the room (metres); None: no free cells.
    bounds : (xmin, ymin, xmax, ymax), optional
        Clip the free region to this box if it leaks to the grid edge.
    """
    from scipy import ndimage  # scipy: slow to import

    occ = np.full(spec.shape, UNKNOWN, dtype=np.int8)
    cells = segment_cells(segments, spec)
    wall = np.zeros(spec.shape, dtype=bool)
    wall[cells[:, 1], cells[:, 0]] = True
    if seed is not None:
        s = spec.world_to_cell(np.asarray(seed, dtype=float).reshape(2))
        if not spec.inside(s):
            raise MapError(f"ground-truth seed {tuple(np.ravel(seed))} lies outside the grid")
        if wall[s[1], s[0]]:
            raise MapError(f"ground-truth seed {tuple(np.ravel(seed))} lies on a wall")
        labels, _ = ndimage.label(~wall)  # 4-connectivity by default
        free = labels == labels[s[1], s[0]]
        if free[0, :].any() or free[-1, :].any() or free[:, 0].any() or free[:, -1].any():
            if bounds is None:
                raise MapError("the world is not closed around the seed and no bounds were given")
            xmin, ymin, xmax, ymax = bounds
            c = spec.cell_to_world(np.stack(np.meshgrid(np.arange(spec.width), np.arange(spec.height)), -1))
            free &= (c[..., 0] >= xmin) & (c[..., 0] <= xmax) & (c[..., 1] >= ymin) & (c[..., 1] <= ymax)
        occ[free] = FREE
    occ[wall] = OCCUPIED
    return occ


def world_map(
    world, spec: GridSpec | None = None, *, seed=None, min_height: float | None = None
) -> np.ndarray:
    """Ground-truth occupancy of a :class:`lego_slam.sim.world.World` on ``spec``.

    Parameters
    ----------
    world : World
        Needs ``.segments(min_height)``, ``.bounds()`` and ``.start`` (the default seed).
    spec : GridSpec, optional
        Default: the report's 20 × 20 m at 5 cm.
    seed : (2,), optional
        Point inside the room; default ``world.start[:2]``.
    min_height : float, optional
        Leave out walls/obstacles lower than this (the lidar's height sees over them);
        default: the scan plane's height, ``robot.base_height + lidar.mount[2]``, when
        the world has a robot and a lidar (as the simulator uses), else 0.
    """
    spec = spec or GridSpec()
    if min_height is None:
        mount = getattr(getattr(world, "lidar", None), "mount", None)
        base = float(getattr(getattr(world, "robot", None), "base_height", 0.0))
        min_height = base + float(mount[2]) if mount is not None and len(mount) >= 3 else 0.0
    try:
        segments = world.segments(min_height)
    except TypeError:
        segments = world.segments()
    if seed is None:
        seed = np.asarray(getattr(world, "start", np.zeros(3)), dtype=float)[:2]
    return rasterize_segments(segments, spec, seed=seed, bounds=world.bounds())


def visible_truth(
    truth: np.ndarray,
    spec: GridSpec,
    viewpoints: np.ndarray,
    max_range: float,
    n_rays: int = 720,
) -> np.ndarray:
    """The part of a true map a lidar at ``viewpoints`` could have seen.

    Rays are cast through ``truth`` from every viewpoint (``n_rays`` over 360°,
    up to ``max_range`` metres) and stop at the first occupied cell.  Free cells
    no ray reaches become unknown; occupied cells stay occupied, so
    :func:`~lego_slam.grid.metrics.score_map` then asks for the wall surfaces
    that faced the robot (recall) while still judging every mapped wall
    against all true walls (precision).

    Parameters
    ----------
    truth : (H, W) int8
        −1 / 0 / 100 (e.g. :func:`world_map`).
    spec : GridSpec
    viewpoints : (P, 2) or (P, 3) float
        Laser positions in the grid's frame, metres (e.g. the true laser poses).
    max_range : float
        Metres.
    n_rays : int
    """
    truth = np.asarray(truth)
    occ = (truth == OCCUPIED).reshape(-1)
    seen = np.zeros(occ.size, dtype=bool)
    pts = np.asarray(viewpoints, dtype=float).reshape(len(viewpoints), -1)[:, :2]
    pts = pts[np.isfinite(pts).all(axis=1)]
    theta = np.linspace(-np.pi, np.pi, n_rays, endpoint=False)
    unit = np.c_[np.cos(theta), np.sin(theta)]
    w, h = spec.width, spec.height
    for p in pts:
        start = spec.world_to_cell(p)
        if not spec.inside(start):
            continue
        ends = spec.world_to_cell(p + max_range * unit)
        x, y, line, last = _trace(start[0], start[1], ends[:, 0], ends[:, 1])
        inside = (x.view(np.uint32) < w) & (y.view(np.uint32) < h)
        flat = np.where(inside, y * w + x, 0)
        blocked = occ[flat] & inside
        # occupied cells met so far along each ray (excluding the current one)
        run = np.cumsum(blocked) - blocked
        first = last - (np.diff(np.r_[-1, last]) - 1)  # index of each ray's first cell
        run = run - run[first][line]
        visible = inside & (run == 0)
        seen[flat[visible]] = True
    out = truth.copy().reshape(-1)
    out[(out == FREE) & ~seen] = UNKNOWN
    return out.reshape(truth.shape)
