"""The true map of a simulated world, on the same grid as an estimated map.

Rules (a choice, documented here and used by :mod:`~lego_slam.grid.metrics`):

- **occupied**: every cell a wall or obstacle edge passes through (the exact
  "supercover" of each segment, not just a Bresenham line between its end
  cells);
- **free**: the cells connected (4-neighbourhood, not crossing an occupied
  cell) to the seed — the robot's start position — i.e. the room the robot
  can see into; obstacle interiors and the outside of the room are not free;
- **unknown** (−1): everything else.

If the seed region reaches the edge of the grid the world is not closed
around the seed; the free region is then clipped to the world's bounding box.
"""

from __future__ import annotations

import numpy as np

from ..errors import MapError
from .grid import FREE, OCCUPIED, UNKNOWN, GridSpec


def segment_cells(segments: np.ndarray, spec: GridSpec) -> np.ndarray:
    """Cells (K, 2) ``[col, row]`` crossed by line segments (M, 4) ``[x0, y0, x1, y1]`` (metres).

    Each segment is cut at every grid line it crosses; the midpoint of every
    piece names one crossed cell (a segment that runs exactly along a grid line
    is assigned to the cells above / right of it).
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
        out.append(np.floor(pts).astype(np.int64))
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
    from scipy import ndimage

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
