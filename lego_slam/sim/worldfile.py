"""Parsing and validation of world YAML files (the schema is in :mod:`lego_slam.sim.world`).

Every check names the file and the field of the problem and raises
:class:`~lego_slam.core.errors.WorldError`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import WorldError
from ..core.geometry import rot2
from .params import lidar_from_mapping, load_robot_file, read_yaml_mapping, robot_from_mapping
from .worldtypes import DICTIONARY_SIZES, MarkerSpec, World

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
    return local @ rot2(yaw).T + c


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
        from .camera import CameraParams  # cv2: slow to import; without it the raw mapping is kept
    except ImportError:
        return dict(mapping)
    return CameraParams.from_dict(mapping, source=source)


def parse_world(path: str | os.PathLike[str]) -> World:
    """Read and validate the world file ``path`` (see :func:`lego_slam.sim.world.load_world`)."""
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

    clearance = robot.footprint_radius  # the whole body, turning on the spot, must fit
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
