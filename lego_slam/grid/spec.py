"""Geometry of an occupancy grid: size, resolution, origin, frame — the ``nav_msgs/OccupancyGrid`` layout.

``origin = (x, y, yaw)`` is the world pose of the *corner* of cell ``(0, 0)``
(its lower-left corner when ``yaw = 0``).  Arrays are ``(height, width)``,
row-major from the origin: column index along +x, row index along +y, so
``array[row, col]`` and the message's ``data[row * width + col]`` are the
same cell.  The default is the report's grid: 20 × 20 m at 5 cm, centred on
the map origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import MapError

#: most cells a grid may have: the log-odds layer (float32) plus the map (int8)
#: and its scratch copies take about 16 bytes a cell, so this is about 4 GiB
MAX_CELLS = 2**28
_BYTES_PER_CELL = 16


def check_cells(width: float, height: float, resolution: float) -> None:
    """Raise :class:`MapError` if a ``width`` x ``height`` grid would need more memory than allowed.

    Called before any array is allocated; the message says how much the grid
    would need, so that a coarser resolution or a smaller size can be chosen.

    Examples
    --------
    >>> check_cells(400, 400, 0.05)
    >>> check_cells(2e7, 2e7, 1e-6)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lego_slam.core.errors.MapError: a 2e+07 x 2e+07 cell grid at 1e-06 m per cell would need ... GiB ...
    """
    cells = float(width) * float(height)
    if not cells <= MAX_CELLS:
        need = cells * _BYTES_PER_CELL / 2**30
        raise MapError(
            f"a {float(width):.3g} x {float(height):.3g} cell grid at {resolution:g} m per cell would need "
            f"{need:.3g} GiB of memory (at most {MAX_CELLS * _BYTES_PER_CELL / 2**30:g} GiB allowed); "
            "choose a coarser resolution or a smaller grid"
        )


@dataclass(frozen=True)
class GridSpec:
    """Size, resolution, origin and frame of an occupancy grid.

    Attributes
    ----------
    width, height : int
        Cells along x (columns) and y (rows).
    resolution : float
        Metres per cell.
    origin : (x, y, yaw)
        World pose of the corner of cell (0, 0), metres and radians.
    frame_id : str
        World frame of the grid.

    Examples
    --------
    >>> spec = GridSpec()
    >>> spec.shape, spec.resolution, spec.origin
    ((400, 400), 0.05, (-10.0, -10.0, 0.0))
    >>> spec.world_to_cell(np.array([[0.0, 0.0], [-10.0, 9.99]])).tolist()
    [[200, 200], [0, 399]]
    """

    width: int = 400
    height: int = 400
    resolution: float = 0.05
    origin: tuple[float, float, float] = (-10.0, -10.0, 0.0)
    frame_id: str = "map"

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise MapError(f"grid size must be positive, got {self.width} x {self.height}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f"grid resolution must be a positive number of metres, got {self.resolution}")
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise MapError(f"grid origin must be three finite numbers (x, y, yaw), got {self.origin}")
        check_cells(self.width, self.height, self.resolution)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))

    @classmethod
    def centred(
        cls,
        size: tuple[float, float] = (20.0, 20.0),
        resolution: float = 0.05,
        centre: tuple[float, float] = (0.0, 0.0),
        frame_id: str = "map",
    ) -> GridSpec:
        """A grid of ``size = (sx, sy)`` metres centred on ``centre``."""
        if not (math.isfinite(resolution) and resolution > 0):
            raise MapError(f"grid resolution must be a positive number of metres, got {resolution}")
        check_cells(size[0] / resolution, size[1] / resolution, resolution)
        w = int(round(size[0] / resolution))
        h = int(round(size[1] / resolution))
        if w <= 0 or h <= 0:
            raise MapError(
                f"a {size[0]:g} x {size[1]:g} m grid at {resolution:g} m per cell has no cells; "
                "choose a finer resolution or a larger grid"
            )
        ox = centre[0] - w * resolution / 2
        oy = centre[1] - h * resolution / 2
        return cls(w, h, resolution, (ox, oy, 0.0), frame_id)

    @classmethod
    def covering(
        cls,
        points: np.ndarray,
        resolution: float = 0.05,
        margin: float = 1.0,
        snap: float = 1.0,
        frame_id: str = "map",
    ) -> GridSpec:
        """The smallest grid (axis-aligned) holding ``points`` (N, 2) plus ``margin`` metres.

        The corners are snapped outwards to multiples of ``snap`` metres (which
        keeps the origin short to write in a map file).
        """
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        p = p[np.isfinite(p).all(axis=1)]
        if len(p) == 0:
            raise MapError("GridSpec.covering: no finite point to cover")
        lo = np.floor((p.min(axis=0) - margin) / snap) * snap
        hi = np.ceil((p.max(axis=0) + margin) / snap) * snap
        if not (math.isfinite(resolution) and resolution > 0):
            raise MapError(f"grid resolution must be a positive number of metres, got {resolution}")
        check_cells((hi[0] - lo[0]) / resolution, (hi[1] - lo[1]) / resolution, resolution)
        w, h = np.ceil((hi - lo) / resolution - 1e-9).astype(int)
        return cls(int(w), int(h), resolution, (float(lo[0]), float(lo[1]), 0.0), frame_id)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``: the array shape."""
        return (self.height, self.width)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` in metres for ``imshow(..., origin="lower")`` (yaw 0)."""
        ox, oy, _ = self.origin
        return (ox, ox + self.width * self.resolution, oy, oy + self.height * self.resolution)

    def world_to_grid(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) → continuous grid coordinates (..., 2) ``[col, row]`` in cells."""
        xy = np.asarray(xy, dtype=float)
        ox, oy, yaw = self.origin
        dx = xy[..., 0] - ox
        dy = xy[..., 1] - oy
        if yaw != 0.0:
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        return np.stack([dx, dy], axis=-1) / self.resolution

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) → integer cells (..., 2) ``[col, row]`` (may lie outside)."""
        return np.floor(self.world_to_grid(xy)).astype(np.int64)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """Cells (..., 2) ``[col, row]`` → world coordinates (..., 2) of their centres."""
        g = (np.asarray(cells, dtype=float) + 0.5) * self.resolution
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack([ox + c * g[..., 0] - s * g[..., 1], oy + s * g[..., 0] + c * g[..., 1]], axis=-1)

    def inside(self, cells: np.ndarray) -> np.ndarray:
        """Boolean mask (...,) of cells (..., 2) ``[col, row]`` inside the grid."""
        cells = np.asarray(cells)
        return (
            (cells[..., 0] >= 0)
            & (cells[..., 0] < self.width)
            & (cells[..., 1] >= 0)
            & (cells[..., 1] < self.height)
        )
