"""The occupancy grid: geometry of the grid, the inverse sensor model, log-odds updates.

Frame and layout (as ``nav_msgs/OccupancyGrid``)
-----------------------------------------------
The grid lives in a fixed world frame (``map``).  ``origin = (x, y, yaw)`` is
the world pose of the *corner* of cell ``(0, 0)`` (its lower-left corner when
``yaw = 0``).  Arrays are ``(height, width)``, row-major from the origin:
column index along +x, row index along +y, so ``array[row, col]`` and the
message's ``data[row * width + col]`` are the same cell.  Plot with
``origin="lower"``.

Defaults (day 6 of the report): 20 × 20 m at 0.05 m per cell, 400 × 400
cells, centred on the map origin, i.e. the robot's start pose for a map built
from odometry (``origin = (-10, -10, 0)``).

Inverse sensor model
--------------------
Each scan changes a cell at most once: cells crossed by a beam (Bresenham)
get the miss log-odds, the cell where a beam ends gets the hit log-odds; a
cell that is both (one beam ends where another passes) counts as a hit.
Returns beyond the model's ``max_range`` clear free space up to
``max_range``; beams without a return (``+inf`` or at/above ``range_max``)
clear it up to ``clear_range``; neither adds a hit.  NaN, ``-inf``, zero and readings below ``range_min`` are ignored.
Log-odds are clamped to ``[logit(p_min), logit(p_max)]`` so that the map can
still change its mind.

When the laser leaves the grid
------------------------------
By default the update is refused with :class:`~lego_slam.core.errors.MapError`
(and the grid is left unchanged); beams that leave the grid are traced up to
its edge.  With ``auto_grow=True`` the grid grows instead, in whole blocks of
``grow_step`` metres, keeping every existing cell where it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.errors import MapError
from .bresenham import _trace
from .model import SensorModel, logit
from .spec import GridSpec

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "GridSpec", "LogOddsGrid", "ScanRays", "SensorModel", "logit"]

UNKNOWN, FREE, OCCUPIED = -1, 0, 100


@dataclass
class ScanRays:
    """Cells one scan touches, as flat indices into the grid (``row * width + col``).

    Attributes
    ----------
    free : (F,) int64
        Cells crossed by beams (may repeat; never the end cell of a hit).
    hit : (H,) int64
        End cells of beams with a return (may repeat).
    """

    free: np.ndarray
    hit: np.ndarray


@dataclass
class LogOddsGrid:
    """An occupancy grid that accumulates scans in log-odds.

    Attributes
    ----------
    spec : GridSpec
    model : SensorModel
    logodds : (height, width) float32
        Log-odds of occupancy, initialised to ``logit(p_prior)``.
    auto_grow : bool
        Grow instead of raising when a scan reaches outside the grid.
    grow_step : float
        Growth in whole blocks of this many metres.
    n_scans : int
        Scans integrated so far.
    """

    spec: GridSpec = field(default_factory=GridSpec)
    model: SensorModel = field(default_factory=SensorModel)
    logodds: np.ndarray | None = None
    auto_grow: bool = False
    grow_step: float = 5.0
    n_scans: int = 0

    def __post_init__(self) -> None:
        if self.logodds is None:
            self.logodds = np.full(self.spec.shape, logit(self.model.p_prior), dtype=np.float32)
        elif self.logodds.shape != self.spec.shape:
            raise MapError(f"logodds shape {self.logodds.shape} does not match the grid {self.spec.shape}")

    # ------------------------------------------------------------------ queries
    def probability(self) -> np.ndarray:
        """(height, width) float: occupancy probability of every cell."""
        return 1.0 / (1.0 + np.exp(-self.logodds.astype(np.float64)))

    def to_occupancy(self) -> np.ndarray:
        """(height, width) int8 in the ``nav_msgs/OccupancyGrid`` convention: −1, 0, 100."""
        occ = np.full(self.spec.shape, UNKNOWN, dtype=np.int8)
        lo = np.float32(logit(self.model.free_thresh))
        hi = np.float32(logit(self.model.occupied_thresh))
        occ[self.logodds < lo] = FREE
        occ[self.logodds > hi] = OCCUPIED
        return occ

    def copy(self) -> LogOddsGrid:
        return replace(self, logodds=self.logodds.copy())

    def reset(self) -> None:
        """Forget everything (every cell back to the prior)."""
        self.logodds[...] = logit(self.model.p_prior)
        self.n_scans = 0

    # ------------------------------------------------------------------ updates
    def rays(
        self,
        ranges: np.ndarray,
        angles: np.ndarray,
        laser_pose: np.ndarray,
        range_min: float = 0.0,
        range_max: float = math.inf,
    ) -> ScanRays:
        """Cells a scan would update, without changing the grid (grows the grid if allowed).

        Parameters
        ----------
        ranges : (B,) float, metres
        angles : (B,) float, radians in the laser frame
        laser_pose : (3,) or (B, 3)
            ``[x, y, yaw]`` of the laser in the grid's frame: one for the scan, or one
            per beam (de-skewing a scan taken while the robot moved; the rays
            then start from the middle beam's position).
        range_min, range_max : float
            The scan's usable range limits, metres.
        """
        r = np.asarray(ranges, dtype=float).reshape(-1)
        a = np.asarray(angles, dtype=float).reshape(-1)
        if r.shape != a.shape:
            raise MapError(f"scan has {r.size} ranges but {a.size} beam angles")
        beam_pose = np.asarray(laser_pose, dtype=float)
        if beam_pose.shape == (r.size, 3) and r.size != 1:
            pose = beam_pose[r.size // 2]  # rays start where the laser was half-way through the sweep
        else:
            beam_pose = beam_pose.reshape(-1)
            if beam_pose.shape != (3,):
                raise MapError(f"laser pose must be [x, y, yaw] or one per beam, got shape {beam_pose.shape}")
            pose = beam_pose
        if not np.isfinite(beam_pose).all():
            raise MapError(f"laser pose must be finite numbers [x, y, yaw], got {pose.tolist()}")
        m = self.model
        far = range_max if m.max_range is None else min(range_max, m.max_range)
        clear = m.clear_range
        if clear is None:
            clear = far
        clear = min(clear, far)
        with np.errstate(invalid="ignore"):
            hit = np.isfinite(r) & (r > 0) & (r >= range_min) & (r < far)
            # a real return beyond max_range: the space up to max_range is free for sure
            long = np.isfinite(r) & (r >= far) & (r < range_max) & (r >= range_min)
            # no return at all (+inf, or at/above range_max): free up to clear_range, maybe
            no_return = (r >= range_max) & (r >= range_min)
        if not (math.isfinite(clear) and clear > 0):
            no_return[:] = False
        if not math.isfinite(far):
            long[:] = False
        use = hit | long | no_return
        if not use.any():
            raise MapError(
                f"scan has no usable beam ({r.size} beams, range limits {range_min}..{range_max} m): "
                "nothing to integrate"
            )
        length = np.where(hit, r, np.where(long, far, clear))[use]
        is_hit = hit[use]
        if beam_pose.ndim == 2:  # de-skewed: every beam from where the laser was when it fired
            bp = beam_pose[use]
            theta = bp[:, 2] + a[use]
            ends = bp[:, :2] + length[:, None] * np.c_[np.cos(theta), np.sin(theta)]
        else:
            theta = pose[2] + a[use]
            ends = pose[:2] + length[:, None] * np.c_[np.cos(theta), np.sin(theta)]
        start = self.spec.world_to_cell(pose[:2])
        if self.auto_grow:
            if not math.isfinite(far) and is_hit.any():
                raise MapError("auto_grow needs a finite range limit: set SensorModel.max_range or range_max")
            self._grow_to_hold(np.vstack([pose[None, :2], ends]))
            start = self.spec.world_to_cell(pose[:2])
        elif not self.spec.inside(start):
            x0, x1, y0, y1 = self.spec.extent
            raise MapError(
                f"laser pose ({pose[0]:.3f}, {pose[1]:.3f}) m is outside the grid "
                f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m (frame {self.spec.frame_id}); "
                "use a bigger grid or auto_grow=True"
            )
        end_cells = self.spec.world_to_cell(ends)
        # a beam reaching far beyond the grid only matters up to the grid's edge: shorten absurd
        # lengths (e.g. 1e9 m with no range limit) to twice the grid's diagonal; their ends lie
        # outside the grid either way, so no hit is lost
        reach = 2 * math.hypot(self.spec.width, self.spec.height)
        d = np.abs(end_cells - start).max(axis=1)
        too_far = d > reach
        if too_far.any():
            scale = reach / d[too_far]
            end_cells[too_far] = start + np.rint((end_cells[too_far] - start) * scale[:, None]).astype(
                np.int64
            )
            is_hit = is_hit & ~too_far
        cx, cy, _, last = _trace(start[0], start[1], end_cells[:, 0], end_cells[:, 1])
        w, h = self.spec.width, self.spec.height
        ok = (cx.view(np.uint32) < w) & (cy.view(np.uint32) < h)
        flat = cy * w + cx
        hit_end = last[is_hit]
        hit_end = hit_end[ok[hit_end]]
        ok[hit_end] = False
        return ScanRays(free=flat[ok], hit=flat[hit_end])

    def apply(self, rays: ScanRays) -> None:
        """Apply one scan's cells (see :meth:`rays`): each cell changes at most once, hits win."""
        m = self.model
        lo, hi = logit(m.p_min), logit(m.p_max)
        flat = self.logodds.reshape(-1)
        old_hit = flat[rays.hit]
        # fancy-index assignment writes each distinct cell once, even if it repeats
        flat[rays.free] = np.clip(flat[rays.free] + m.l_miss, lo, hi)
        flat[rays.hit] = np.clip(old_hit + m.l_hit, lo, hi)
        self.n_scans += 1

    def integrate(
        self,
        ranges: np.ndarray,
        angles: np.ndarray,
        laser_pose: np.ndarray,
        range_min: float = 0.0,
        range_max: float = math.inf,
    ) -> ScanRays:
        """Integrate one scan taken from ``laser_pose``; return the cells it touched.

        Raises :class:`MapError` (leaving the grid unchanged) for a non-finite
        pose, a scan without a usable beam, or a laser outside the grid
        (unless ``auto_grow``).
        """
        rays = self.rays(ranges, angles, laser_pose, range_min, range_max)
        self.apply(rays)
        return rays

    # ------------------------------------------------------------------ growth
    def _grow_to_hold(self, points: np.ndarray) -> None:
        g = self.spec.world_to_grid(points)
        lo = np.floor(g.min(axis=0)).astype(int)
        hi = np.floor(g.max(axis=0)).astype(int)
        w, h = self.spec.width, self.spec.height
        if lo[0] >= 0 and lo[1] >= 0 and hi[0] < w and hi[1] < h:
            return
        block = max(1, int(round(self.grow_step / self.spec.resolution)))
        left = block * int(math.ceil(max(0, -lo[0]) / block))
        below = block * int(math.ceil(max(0, -lo[1]) / block))
        right = block * int(math.ceil(max(0, hi[0] - w + 1) / block))
        above = block * int(math.ceil(max(0, hi[1] - h + 1) / block))
        self.grow(left, right, below, above)

    def grow(self, left: int, right: int, below: int, above: int) -> None:
        """Add cells on each side (columns left/right, rows below/above); old cells keep their place."""
        if min(left, right, below, above) < 0:
            raise MapError("grow: cell counts must be non-negative")
        ox, oy, yaw = self.spec.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = -left * self.spec.resolution, -below * self.spec.resolution
        new_spec = replace(
            self.spec,
            width=self.spec.width + left + right,
            height=self.spec.height + below + above,
            origin=(ox + c * dx - s * dy, oy + s * dx + c * dy, yaw),
        )
        new = np.full(new_spec.shape, logit(self.model.p_prior), dtype=np.float32)
        new[below : below + self.spec.height, left : left + self.spec.width] = self.logodds
        self.spec, self.logodds = new_spec, new
