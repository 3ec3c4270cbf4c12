"""Visual SLAM with ArUco landmarks: the report's mapper, a bundle-adjusted map, localisation.

* :mod:`.observe` — every marker sighting of a recording (corners + IPPE pose);
* :mod:`.baseline` — the report's ``updateMap`` (Listings 2–3), chaining markers;
* :mod:`.graph` — co-visibility graph, spanning-tree initial map;
* :mod:`.bundle` — joint optimisation of markers and cameras on corner reprojection;
* :mod:`.mapper` — the improved pipeline (:func:`build_marker_map`);
* :mod:`.localize` — robust multi-marker PnP against a fixed map, with tracking;
* :mod:`.smoother` — all camera poses at once: corners + a constant-velocity prior (free 6 DOF);
* :mod:`.planar` — the same for a robot on a flat floor: (x, y, yaw) with a motion prior;
* :mod:`.motion`, :mod:`.relpose` — the robot's odometry as relative-pose priors of the map;
* :mod:`.incremental`, :mod:`.walls`, :mod:`.synthetic` — tracking start, wall planes, test scenes;
* :mod:`.priors`, :mod:`.lie` — prior terms of the bundle adjustment, SO(3) helpers;
* :mod:`.markermap` — the map, the true layout, errors after rigid alignment;
* :mod:`.export` — ``markers.csv`` / YAML, TUM trajectories, a ROS 2 bag for RViz/Foxglove.

Frames: every map, and every camera or robot pose located in it, is in the
frame :data:`MARKER_MAP_FRAME` (``"marker_map"``), z up (REP 103): origin the
centre of the map's root marker (the first one seen), z the vertical, x the
root marker's x axis made horizontal (:mod:`.markermap`).  ``T_map_m`` maps
marker-frame points into it; cameras are optical frames.
"""

from .baseline import BaselineResult, baseline_map, update_map
from .bundle import BundleConfig, BundleResult, bundle_adjust
from .graph import CovisibilityGraph, covisibility_graph, spanning_tree_map
from .localize import Localization, localize
from .mapper import MapperConfig, MapperResult, build_marker_map
from .markermap import (
    MARKER_MAP_FRAME,
    WALL_UP,
    MapAccuracy,
    MarkerMap,
    map_error,
    marker_map_frame,
    root_to_marker_map,
    true_map,
)
from .observe import Observations, observe_frames, observe_recording
from .planar import PlanarConfig, floor_frame, localize_planar
from .smoother import SmootherConfig, smooth_localization

__all__ = [
    "MARKER_MAP_FRAME",
    "WALL_UP",
    "BaselineResult",
    "BundleConfig",
    "BundleResult",
    "CovisibilityGraph",
    "Localization",
    "MapAccuracy",
    "MapperConfig",
    "MapperResult",
    "MarkerMap",
    "Observations",
    "PlanarConfig",
    "SmootherConfig",
    "baseline_map",
    "build_marker_map",
    "bundle_adjust",
    "covisibility_graph",
    "floor_frame",
    "localize",
    "localize_planar",
    "map_error",
    "marker_map_frame",
    "observe_frames",
    "observe_recording",
    "root_to_marker_map",
    "smooth_localization",
    "spanning_tree_map",
    "true_map",
    "update_map",
]
