"""World files: the room the simulated robot drives in (walls, obstacles, ArUco markers, robot).

A world is a YAML file that a teacher can write without touching code.
Everything is in the ``map`` frame, metres; angles in degrees in the file.

Schema
------
::

    name: room                       # optional label
    description: "..."               # optional
    robot_file: robots/ev3.yaml      # optional; robot/lidar/camera sections, path relative to this file
    robot: {track_width: 0.13}       # optional overrides of RobotParams fields
    lidar: {range_max: 5.6}          # optional overrides of LidarParams fields
    camera: {}                       # optional overrides of the camera parameters
    start: [0.8, 0.8, 0.0]           # optional start pose [x, y, yaw_deg] of base_link
    spin_at: [2.4, 1.8]              # optional: where the 'spin' scenario turns (default: free centre)
    routes:                          # optional named waypoint lists [x, y] for scenarios
      loop: [[0.8, 0.8], [4.0, 0.8], [4.0, 2.2], [0.8, 0.8]]
    walls:                           # list of polylines (at least one)
      - name: outer                  # unique name, markers refer to it
        points: [[0, 0], [5, 0], [5, 4], [0, 4]]
        closed: true                 # join the last point to the first
        height: 1.0                  # optional, metres (default 1.0)
    obstacles:                       # list of closed polygons (optional)
      - name: cabinet
        points: [[4.2, 0.1], [4.9, 0.1], [4.9, 0.5], [4.2, 0.5]]
        height: 0.8                  # optional, metres: lower than the lidar = invisible to it
      - name: box
        box: {center: [2.0, 1.0], size: [0.4, 0.3], yaw: 30}   # rectangle shorthand
    markers:
      dictionary: DICT_4X4_100       # default cv2.aruco dictionary name
      size: 0.12                     # default black-square edge length, metres
      height: 0.25                   # default centre height above the floor, metres
      rows:                          # evenly spaced markers along one wall segment
        - {wall: outer, segment: 0, first_id: 0, spacing: 0.3, margin: 0.25}
      list:                          # single markers
        - {id: 90, wall: partition, segment: 0, along: 0.5, facing: left}

A marker row/list entry names a ``wall`` and a ``segment`` (index of the edge
from ``points[k]`` to ``points[k+1]``); ``along`` is the distance from
``points[k]`` to the marker centre (rows: ``margin`` to the first, then every
``spacing`` while at least ``margin`` is left at the end; optional ``count``
caps the number).  ``facing`` is ``inside`` (default: towards the interior
of a closed wall), ``left`` or ``right`` of the segment direction.  Optional
per-entry ``size``, ``height`` and ``dictionary`` override the defaults.  Ids
must be unique and valid for their dictionary.

Marker frame (OpenCV's ArUco convention): origin at the marker centre, z out
of the wall into the room, x to the marker's right as seen from the room, y up.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import WorldError
from .params import (
    LidarParams,
    RobotParams,
    lidar_from_mapping,
    load_robot_file,
    read_yaml_mapping,
    robot_from_mapping,
)

#: number of ids of each cv2.aruco predefined dictionary
DICTIONARY_SIZES = {f"DICT_{b}X{b}_{n}": n for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)} | {
    "DICT_ARUCO_ORIGINAL": 1024
}

_TOP_KEYS = {
    "name",
    "description",
    "robot_file",
    "robot",
    "lidar",
    "camera",
    "start",
    "spin_at",
    "routes",
    "walls",
    "obstacles",
    "markers",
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
    """A loaded world (see the module docstring for the file schema).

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
        from .geometry2d import point_segment_distance, points_in_polygon

        pts = np.atleast_2d(np.asarray(points, dtype=float))
        ok = point_segment_distance(pts, self.segments()).min(axis=1) >= clearance
        for poly in self.obstacles:
            ok &= ~points_in_polygon(pts, poly)
        return ok


def _points(value: Any, where: str, *, min_points: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise WorldError(f"{where} must be a list of [x, y] pairs of numbers") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < min_points:
        raise WorldError(
            f"{where} must be a list of at least {min_points} [x, y] pairs, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise WorldError(f"{where} holds non-finite coordinates")
    if np.any(np.linalg.norm(np.diff(arr, axis=0), axis=1) == 0):
        raise WorldError(f"{where} repeats a point (zero-length edge)")
    return arr


def _number(d: dict, key: str, default: float | None, where: str, *, positive: bool = False) -> float:
    if key not in d:
        if default is None:
            raise WorldError(f"{where}: missing '{key}'")
        return float(default)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
        raise WorldError(f"{where}.{key} must be a number, got {v!r}")
    if positive and v <= 0:
        raise WorldError(f"{where}.{key} must be positive, got {v!r}")
    return float(v)


def _check_keys(d: Any, allowed: set[str], where: str) -> dict:
    if not isinstance(d, dict):
        raise WorldError(f"{where} must be a mapping, got {type(d).__name__}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise WorldError(f"{where}: unknown field(s) {unknown} (allowed: {sorted(allowed)})")
    return d


def _box(spec: Any, where: str) -> np.ndarray:
    spec = _check_keys(spec, {"center", "size", "yaw"}, where)
    c = _points([spec.get("center")], f"{where}.center", min_points=1)[0]
    size = np.asarray(_points([spec.get("size")], f"{where}.size", min_points=1)[0])
    if np.any(size <= 0):
        raise WorldError(f"{where}.size must be positive")
    yaw = np.radians(_number(spec, "yaw", 0.0, where))
    hx, hy = size / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    return local @ R.T + c


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _marker_pose(a: np.ndarray, b: np.ndarray, along: float, height: float, normal: np.ndarray) -> np.ndarray:
    """Marker frame: z = wall normal into the room, y = up, x = z_map × normal (right as seen from the room)."""
    d = (b - a) / np.linalg.norm(b - a)
    centre = a + along * d
    z = np.array([normal[0], normal[1], 0.0])
    y = np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    T[:3, 3] = [centre[0], centre[1], height]
    return T


def _parse_markers(spec: Any, walls: dict[str, tuple[np.ndarray, bool]], src: str) -> list[MarkerSpec]:
    spec = _check_keys(spec, {"dictionary", "size", "height", "rows", "list"}, f"{src}: 'markers'")
    dictionary = spec.get("dictionary", "DICT_4X4_100")
    size = _number(spec, "size", 0.12, f"{src}: markers", positive=True)
    height = _number(spec, "height", 0.25, f"{src}: markers", positive=True)
    entries: list[tuple[str, dict, list[float]]] = []  # (where, entry, alongs)
    common = {"wall", "segment", "facing", "size", "height", "dictionary"}
    for kind in ("rows", "list"):
        items = spec.get(kind, []) or []
        if not isinstance(items, list):
            raise WorldError(f"{src}: 'markers.{kind}' must be a list")
        for i, e in enumerate(items):
            where = f"{src}: 'markers.{kind}[{i}]'"
            extra = {"first_id", "spacing", "margin", "count"} if kind == "rows" else {"id", "along"}
            _check_keys(e, common | extra, where)
            entries.append((where, e, kind))
    out: list[MarkerSpec] = []
    for where, e, kind in entries:
        wname = e.get("wall")
        if wname not in walls:
            raise WorldError(f"{where}.wall: unknown wall {wname!r} (walls: {sorted(walls)})")
        pts, closed = walls[wname]
        seg = e.get("segment", 0)
        nseg = len(pts) - 1
        if isinstance(seg, bool) or not isinstance(seg, int) or not 0 <= seg < nseg:
            raise WorldError(f"{where}.segment must be an integer in 0..{nseg - 1}, got {seg!r}")
        a, b = pts[seg], pts[seg + 1]
        length = float(np.linalg.norm(b - a))
        d = (b - a) / length
        left = np.array([-d[1], d[0]])
        facing = e.get("facing", "inside")
        if facing == "inside":
            if not closed:
                raise WorldError(f"{where}.facing: wall {wname!r} is not closed, use 'left' or 'right'")
            normal = left if _signed_area(pts[:-1]) > 0 else -left
        elif facing in ("left", "right"):
            normal = left if facing == "left" else -left
        else:
            raise WorldError(f"{where}.facing must be 'inside', 'left' or 'right', got {facing!r}")
        msize = _number(e, "size", size, where, positive=True)
        mheight = _number(e, "height", height, where, positive=True)
        mdict = e.get("dictionary", dictionary)
        if mdict not in DICTIONARY_SIZES:
            raise WorldError(f"{where}: unknown ArUco dictionary {mdict!r} (e.g. DICT_4X4_100, DICT_6X6_250)")
        if kind == "rows":
            spacing = _number(e, "spacing", None, where, positive=True)
            margin = _number(e, "margin", spacing / 2, where)
            alongs = list(np.arange(margin, length - margin + 1e-9, spacing))
            if "count" in e:
                alongs = alongs[: int(e["count"])]
            first = e.get("first_id")
            if isinstance(first, bool) or not isinstance(first, int):
                raise WorldError(f"{where}.first_id must be an integer, got {first!r}")
            ids = [first + k for k in range(len(alongs))]
        else:
            along = _number(e, "along", None, where)
            alongs, ids = [along], [e.get("id")]
            if isinstance(ids[0], bool) or not isinstance(ids[0], int):
                raise WorldError(f"{where}.id must be an integer, got {ids[0]!r}")
        for mid, s in zip(ids, alongs):
            if not msize / 2 <= s <= length - msize / 2:
                raise WorldError(
                    f"{where}: marker {mid} at {s:.3f} m does not fit on the {length:.3f} m segment"
                )
            if not 0 <= mid < DICTIONARY_SIZES[mdict]:
                raise WorldError(f"{where}: id {mid} is outside {mdict} (0..{DICTIONARY_SIZES[mdict] - 1})")
            out.append(MarkerSpec(int(mid), mdict, msize, _marker_pose(a, b, s, mheight, normal), wname))
    seen: dict[tuple[str, int], int] = {}
    for m in out:
        key = (m.dictionary, m.id)
        if key in seen:
            raise WorldError(f"{src}: 'markers': id {m.id} ({m.dictionary}) is used twice")
        seen[key] = 1
    return out


def make_camera_params(mapping: Any, *, source: str) -> Any:
    """Camera parameters from a YAML mapping, via ``lego_slam.sim.camera.CameraParams``.

    Returns the plain mapping while the camera module is absent (see ``record.py``).
    """
    mapping = {} if mapping is None else mapping
    if not isinstance(mapping, dict):
        raise WorldError(f"{source}: 'camera' must be a mapping")
    try:
        from .camera import CameraParams
    except ImportError:
        return dict(mapping)
    return CameraParams.from_dict(mapping, source=source)


def load_world(path: str | os.PathLike[str]) -> World:
    """Load and validate a world YAML file.

    Parameters
    ----------
    path : path
        The world file (schema in the module docstring).

    Returns
    -------
    World

    Raises
    ------
    WorldError
        Unreadable file, bad YAML, or a bad field (the message names the file and the field).

    Examples
    --------
    >>> from lego_slam import data
    >>> w = load_world(data.path("worlds/room.yaml"))
    >>> w.segments().shape[1], len(w.markers) > 40
    (4, True)
    """
    p = Path(path)
    src = str(p)
    d = read_yaml_mapping(p)
    unknown = sorted(set(d) - _TOP_KEYS)
    if unknown:
        raise WorldError(f"{src}: unknown top-level field(s) {unknown} (allowed: {sorted(_TOP_KEYS)})")

    robot_map: dict = {}
    lidar_map: dict = {}
    camera_map: dict = {}
    if "robot_file" in d:
        rf = d["robot_file"]
        if not isinstance(rf, str):
            raise WorldError(f"{src}: 'robot_file' must be a path string")
        rpath = (p.parent / rf).resolve()
        try:
            rd = read_yaml_mapping(rpath)
            load_robot_file(rpath)  # validates the file on its own
        except WorldError as exc:
            raise WorldError(f"{src}: 'robot_file': {exc}") from None
        robot_map = dict(rd.get("robot") or {})
        lidar_map = dict(rd.get("lidar") or {})
        camera_map = dict(rd.get("camera") or {})
    for key, target in (("robot", robot_map), ("lidar", lidar_map), ("camera", camera_map)):
        if key in d:
            _check_keys(d[key], set(d[key]) if isinstance(d[key], dict) else set(), f"{src}: '{key}'")
            for k, v in d[key].items():
                if isinstance(v, dict) and isinstance(target.get(k), dict):
                    target[k] = {**target[k], **v}
                else:
                    target[k] = v
    robot = robot_from_mapping(robot_map, source=src)
    lidar = lidar_from_mapping(lidar_map, source=src)
    camera = make_camera_params(camera_map, source=src)

    raw_walls = d.get("walls")
    if not isinstance(raw_walls, list) or not raw_walls:
        raise WorldError(f"{src}: 'walls' must be a non-empty list of polylines")
    walls, wnames, wheights = [], [], []
    wall_index: dict[str, tuple[np.ndarray, bool]] = {}
    for i, w in enumerate(raw_walls):
        where = f"{src}: 'walls[{i}]'"
        _check_keys(w, {"name", "points", "closed", "height"}, where)
        name = str(w.get("name", f"wall{i}"))
        if name in wall_index:
            raise WorldError(f"{where}.name: duplicate wall name {name!r}")
        closed = w.get("closed", False)
        if not isinstance(closed, bool):
            raise WorldError(f"{where}.closed must be true or false")
        pts = _points(w.get("points"), f"{where}.points", min_points=3 if closed else 2)
        if closed and not np.allclose(pts[0], pts[-1]):
            pts = np.vstack([pts, pts[:1]])
        walls.append(pts)
        wnames.append(name)
        wheights.append(_number(w, "height", 1.0, where, positive=True))
        wall_index[name] = (pts, closed)

    obstacles, onames, oheights = [], [], []
    raw_obs = d.get("obstacles", []) or []
    if not isinstance(raw_obs, list):
        raise WorldError(f"{src}: 'obstacles' must be a list")
    for i, o in enumerate(raw_obs):
        where = f"{src}: 'obstacles[{i}]'"
        _check_keys(o, {"name", "points", "box", "height"}, where)
        if ("points" in o) == ("box" in o):
            raise WorldError(f"{where}: give exactly one of 'points' or 'box'")
        poly = (
            _points(o["points"], f"{where}.points", min_points=3)
            if "points" in o
            else _box(o["box"], f"{where}.box")
        )
        if np.allclose(poly[0], poly[-1]):
            poly = poly[:-1]
        if abs(_signed_area(poly)) < 1e-9:
            raise WorldError(f"{where}: polygon has zero area")
        obstacles.append(poly)
        onames.append(str(o.get("name", f"obstacle{i}")))
        oheights.append(_number(o, "height", 1.0, where, positive=True))

    markers = _parse_markers(d["markers"], wall_index, src) if "markers" in d else []

    start = d.get("start", [0.0, 0.0, 0.0])
    try:
        start_arr = np.asarray(start, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise WorldError(f"{src}: 'start' must be [x, y, yaw_deg], got {start!r}") from None
    start_arr[2] = np.radians(start_arr[2])

    clearance = robot.track_width / 2
    spin_at = None
    if "spin_at" in d:
        spin_at = _points([d["spin_at"]], f"{src}: 'spin_at'", min_points=1)[0]
    routes: dict[str, np.ndarray] = {}
    raw_routes = d.get("routes", {}) or {}
    if not isinstance(raw_routes, dict):
        raise WorldError(f"{src}: 'routes' must be a mapping of name -> list of [x, y]")
    for rname, pts in raw_routes.items():
        routes[str(rname)] = _points(pts, f"{src}: 'routes.{rname}'", min_points=2)

    world = World(
        walls=walls,
        obstacles=obstacles,
        markers=markers,
        robot=robot,
        lidar=lidar,
        camera=camera,
        start=start_arr,
        spin_at=spin_at,
        routes=routes,
        wall_names=wnames,
        obstacle_names=onames,
        wall_heights=wheights,
        obstacle_heights=oheights,
        name=str(d.get("name", p.stem)),
        path=p,
    )
    xmin, ymin, xmax, ymax = world.bounds()
    if not (xmin < start_arr[0] < xmax and ymin < start_arr[1] < ymax):
        raise WorldError(f"{src}: 'start' {list(start)} is outside the walls' bounds {world.bounds()}")
    if not world.is_free(start_arr[:2], clearance=clearance)[0]:
        raise WorldError(f"{src}: 'start' {list(start)} is inside an obstacle or too close to a wall")
    if spin_at is not None and not world.is_free(spin_at, clearance=clearance)[0]:
        raise WorldError(f"{src}: 'spin_at' {spin_at.tolist()} is inside an obstacle or too close to a wall")
    for rname, pts in routes.items():
        bad = ~world.is_free(pts, clearance=clearance)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise WorldError(
                f"{src}: 'routes.{rname}[{k}]' {pts[k].tolist()} is inside an obstacle or too close to a wall"
            )
    return world
