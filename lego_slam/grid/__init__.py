"""Occupancy-grid mapping (day 6 of the report): poses + lidar scans → a map Nav2 can load.

- :mod:`~lego_slam.grid.bresenham` — Bresenham ray tracing, scalar (to learn) and vectorised (to use)
- :mod:`~lego_slam.grid.spec` — the grid's geometry (size, resolution, origin, frame)
- :mod:`~lego_slam.grid.model` — the inverse sensor model (hit, miss, prior, clamping, ranges)
- :mod:`~lego_slam.grid.grid` — the log-odds grid and its scan update
- :mod:`~lego_slam.grid.mapping` — the mapper, and the report's first attempts for comparison
- :mod:`~lego_slam.grid.mapfile` — ROS map_server / Nav2 map files (PGM + YAML), ``/map`` in a bag
- :mod:`~lego_slam.grid.groundtruth` — the true map of a simulated world
- :mod:`~lego_slam.grid.metrics` — how good is a map (precision, recall, free-space IoU)
"""

from .bresenham import bresenham, bresenham_many
from .grid import FREE, OCCUPIED, UNKNOWN, GridSpec, LogOddsGrid, ScanRays, SensorModel, logit
from .groundtruth import rasterize_segments, segment_cells, visible_truth, world_map
from .mapfile import MapMetadata, load_map, read_pgm, save_map, write_map_bag
from .mapping import (
    MappingConfig,
    MapResult,
    anchor_start,
    beam_poses,
    build_map,
    laser_poses,
    scan_poses,
    threshold_map,
)
from .metrics import MapScore, endpoint_hit_fraction, score_map

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "GridSpec",
    "LogOddsGrid",
    "MapMetadata",
    "MapResult",
    "MapScore",
    "MappingConfig",
    "ScanRays",
    "SensorModel",
    "anchor_start",
    "beam_poses",
    "bresenham",
    "bresenham_many",
    "build_map",
    "endpoint_hit_fraction",
    "laser_poses",
    "load_map",
    "logit",
    "rasterize_segments",
    "read_pgm",
    "save_map",
    "scan_poses",
    "score_map",
    "segment_cells",
    "threshold_map",
    "visible_truth",
    "world_map",
    "write_map_bag",
]
