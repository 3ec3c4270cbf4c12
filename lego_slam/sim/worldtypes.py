"""The data a world file describes: :class:`World` (walls, obstacles, markers, robot) and :class:`MarkerSpec`.

The file schema and :func:`~lego_slam.sim.world.load_world` are in :mod:`lego_slam.sim.world`;
:mod:`lego_slam.sim.worldfile` parses and validates the YAML into these classes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .geometry2d import point_segment_distance, points_in_polygon
from .params import LidarParams, RobotParams

__all__ = ["DICTIONARY_SIZES", "MarkerSpec", "World"]

#: number of ids of each cv2.aruco predefined dictionary
DICTIONARY_SIZES = {f"DICT_{b}X{b}_{n}": n for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)} | {
    "DICT_ARUCO_ORIGINAL": 1024,
    "DICT_ARUCO_MIP_36h12": 250,
    "DICT_APRILTAG_16h5": 30,
    "DICT_APRILTAG_25h9": 35,
    "DICT_APRILTAG_36h10": 2320,
    "DICT_APRILTAG_36h11": 587,
}


@dataclass(frozen=True)
class MarkerSpec:
    """One ArUco marker on a wall.

    Attributes
    ----------
    id : int
    dictionary : str
        cv2.aruco dictionary name, e.g. ``"DICT_4X4_100"``.
    size : float
        Edge length of the black square, metres.
    T_map_marker : (4, 4) float
        Pose of the marker frame in ``map``.
    wall : str
        Name of the wall it is stuck on.
    """

    id: int
    dictionary: str
    size: float
    T_map_marker: np.ndarray
    wall: str = ""

    @property
    def position(self) -> np.ndarray:
        """``(3,)`` marker centre in ``map``."""
        return self.T_map_marker[:3, 3]

    def corners(self) -> np.ndarray:
        """``(4, 3)`` corners in ``map`` in OpenCV order: top-left, top-right, bottom-right, bottom-left."""
        h = self.size / 2.0
        local = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
        return local @ self.T_map_marker[:3, :3].T + self.T_map_marker[:3, 3]


@dataclass
class World:
    """A loaded world (the file schema is in :mod:`lego_slam.sim.world`).

    Attributes
    ----------
    walls : list of (K, 2) float
        Wall polylines in ``map``, metres (closed walls repeat their first point at the end).
    obstacles : list of (K, 2) float
        Closed obstacle polygons (first point not repeated).
    wall_names, obstacle_names : list of str
    wall_heights, obstacle_heights : list of float
        Metres above the floor.
    markers : list of MarkerSpec
    robot : RobotParams
    lidar : LidarParams
    camera : CameraParams (``lego_slam.sim.camera``) or the raw mapping
        The camera parameters; a plain dict only while the renderer module is absent.
    start : (3,) float
        Start pose ``[x, y, yaw]`` (radians) of ``base_link`` in ``map``.
    spin_at : (2,) float or None
        Where the ``spin`` scenario turns on the spot.
    routes : dict of str to (K, 2) float
        Named waypoint lists (``"loop"`` drives the ``loop`` scenario).
    name, path : str, Path or None
    """

    walls: list[np.ndarray]
    obstacles: list[np.ndarray] = field(default_factory=list)
    markers: list[MarkerSpec] = field(default_factory=list)
    robot: RobotParams = field(default_factory=RobotParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    camera: Any = None
    start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    spin_at: np.ndarray | None = None
    routes: dict[str, np.ndarray] = field(default_factory=dict)
    wall_names: list[str] = field(default_factory=list)
    obstacle_names: list[str] = field(default_factory=list)
    wall_heights: list[float] = field(default_factory=list)
    obstacle_heights: list[float] = field(default_factory=list)
    name: str = ""
    path: Path | None = None

    def _edges(self, min_height: float) -> list[tuple[np.ndarray, float]]:
        out = []
        heights = self.wall_heights or [np.inf] * len(self.walls)
        for line, h in zip(self.walls, heights):
            if h > min_height:
                out.append((np.hstack([line[:-1], line[1:]]), h))
        oheights = self.obstacle_heights or [np.inf] * len(self.obstacles)
        for poly, h in zip(self.obstacles, oheights):
            if h > min_height:
                closed = np.vstack([poly, poly[:1]])
                out.append((np.hstack([closed[:-1], closed[1:]]), h))
        return out

    def segments(self, min_height: float = 0.0) -> np.ndarray:
        """Every wall and obstacle edge as ``(M, 4)`` rows ``[x0, y0, x1, y1]``, metres, ``map``.

        Parameters
        ----------
        min_height : float
            Leave out walls/obstacles not taller than this (e.g. the lidar's
            height: a low box is invisible to a lidar mounted above it).
        """
        edges = self._edges(min_height)
        return np.vstack([e for e, _ in edges]) if edges else np.zeros((0, 4))

    def segment_heights(self, min_height: float = 0.0) -> np.ndarray:
        """``(M,)`` height (metres) of each edge of :meth:`segments` (same order and filter)."""
        edges = self._edges(min_height)
        return np.concatenate([np.full(len(e), h) for e, h in edges]) if edges else np.zeros(0)

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of all walls and obstacles, metres."""
        pts = np.vstack(self.walls + self.obstacles)
        return (
            float(pts[:, 0].min()),
            float(pts[:, 1].min()),
            float(pts[:, 0].max()),
            float(pts[:, 1].max()),
        )

    def marker(self, marker_id: int) -> MarkerSpec:
        """The marker with ``marker_id``; ``KeyError`` if there is none."""
        for m in self.markers:
            if m.id == marker_id:
                return m
        raise KeyError(f"world {self.name!r} has no marker {marker_id}")

    def is_free(self, points: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """``(N,)`` bool: points ``(N, 2)`` at least ``clearance`` from every edge and outside obstacles."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        ok = point_segment_distance(pts, self.segments()).min(axis=1) >= clearance
        for poly in self.obstacles:
            ok &= ~points_in_polygon(pts, poly)
        return ok
