"""Marker-map files: ``markers.csv``, ``markers.yaml``, TUM trajectories, a ROS 2 bag for RViz/Foxglove.

``markers.csv`` has a header and one line per marker: ``id, x, y, z, qx, qy,
qz, qw`` (metres, quaternion xyzw of ``T_map_m``).  ``markers.yaml`` holds
the same poses with the dictionary, the size, the frame and how the map was
made.  The bag has the marker poses on ``/tf_static`` (``marker_map →
marker_<id>``: the map's frame, :data:`~.markermap.MARKER_MAP_FRAME`), a
``visualization_msgs/MarkerArray`` on ``/markers`` (a thin cube per marker and
its id as text), and, given a localisation, the camera pose on
``/camera_pose`` and its path on ``/camera_path``.  Every file is written
atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from ..core.atomic import write_text
from ..core.errors import MarkerError
from ..core.geometry import pos_quat_from_transform, transform_from_pos_quat
from ..io.writer import BagWriter
from .markermap import MARKER_MAP_FRAME, MarkerMap

CSV_HEADER = "id,x,y,z,qx,qy,qz,qw"


def write_markers_csv(path: str | os.PathLike[str], mm: MarkerMap) -> Path:
    """Write ``markers.csv`` (see the module docstring)."""
    lines = [CSV_HEADER]
    for i, T in zip(mm.ids, mm.T):
        p, q = pos_quat_from_transform(T)
        lines.append(f"{int(i)}," + ",".join(f"{v:.6f}" for v in (*p, *q)))
    return write_text(path, "\n".join(lines) + "\n")


def read_markers_csv(path: str | os.PathLike[str], size: float, dictionary: str = "") -> MarkerMap:
    """Read a ``markers.csv``; :class:`MarkerError` naming the file and line on bad content."""
    path = Path(path)
    try:
        rows = path.read_text().splitlines()
    except OSError as exc:
        raise MarkerError(f"{path}: cannot read ({exc.strerror})") from None
    if not rows or rows[0].replace(" ", "") != CSV_HEADER:
        raise MarkerError(f"{path}: first line must be {CSV_HEADER!r}")
    ids, T = [], []
    for n, line in enumerate(rows[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        try:
            vals = [float(v) for v in parts[1:]]
            ids.append(int(parts[0]))
        except ValueError:
            raise MarkerError(f"{path}:{n}: not numbers: {line!r}") from None
        if len(vals) != 7:
            raise MarkerError(f"{path}:{n}: expected 8 columns, got {len(parts)}")
        T.append(transform_from_pos_quat(vals[:3], np.array(vals[3:]) / np.linalg.norm(vals[3:])))
    return MarkerMap(ids, np.array(T).reshape(-1, 4, 4), size, dictionary, method=f"read from {path.name}")


def map_to_dict(mm: MarkerMap) -> dict:
    out = {
        "frame_id": mm.frame_id,
        "root": int(mm.root),
        "dictionary": mm.dictionary,
        "size": float(mm.size),
        "method": mm.method,
        "info": {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in mm.info.items()},
        "markers": [],
    }
    for i, T in zip(mm.ids, mm.T):
        p, q = pos_quat_from_transform(T)
        out["markers"].append(
            {
                "id": int(i),
                "position": [round(float(v), 6) for v in p],
                "orientation": [round(float(v), 7) for v in q],
            }
        )
    return out


def write_markers_yaml(path: str | os.PathLike[str], mm: MarkerMap, extra: dict | None = None) -> Path:
    """Write ``markers.yaml``; ``extra`` (plain data) is stored under ``run``."""
    d = map_to_dict(mm)
    if extra:
        d["run"] = extra
    return write_text(path, yaml.safe_dump(d, sort_keys=False))


def read_markers_yaml(path: str | os.PathLike[str]) -> MarkerMap:
    path = Path(path)
    try:
        d = yaml.safe_load(path.read_text())
        ms = d["markers"]
        ids = [int(m["id"]) for m in ms]
        T = [transform_from_pos_quat(m["position"], m["orientation"]) for m in ms]
        frame = d.get("frame_id", MARKER_MAP_FRAME)
        return MarkerMap(ids, np.array(T).reshape(-1, 4, 4), float(d["size"]), d.get("dictionary", ""),
                         int(d.get("root", -1)), frame, d.get("method", ""))  # fmt: skip
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise MarkerError(f"{path}: not a marker map YAML ({exc})") from None


def marker_visuals(mm: MarkerMap, frame_id: str = MARKER_MAP_FRAME) -> list[dict]:
    """``BagWriter.marker_array`` dicts: a 2 mm thick square per marker and its id as text."""
    out = []
    for k, (i, T) in enumerate(zip(mm.ids, mm.T)):
        out.append({"type": "cube", "id": 2 * k, "ns": "markers", "frame_id": frame_id, "pose": T,
                    "scale": (mm.size, mm.size, 0.002), "color": (0.1, 0.1, 0.1, 1.0)})  # fmt: skip
        Tt = T.copy()
        Tt[:3, 3] = T[:3, 3] + T[:3, :3] @ np.array([0.0, 0.75 * mm.size, 0.0])
        out.append({"type": "text", "id": 2 * k + 1, "ns": "ids", "frame_id": frame_id, "pose": Tt,
                    "scale": (0.0, 0.0, 0.06), "color": (1.0, 0.3, 0.0, 1.0), "text": str(int(i))})  # fmt: skip
    return out


def write_marker_map_bag(
    path: str | os.PathLike[str], mm: MarkerMap, stamp: float = 0.0, localization=None
) -> Path:
    """ROS 2 bag folder with the map and optionally the camera.

    The marker frames go on ``/tf_static`` and the ``MarkerArray`` on ``/markers``, both
    recorded transient-local (latched), so RViz2 or Foxglove show the map at any point of
    playback.
    """
    frame = mm.frame_id
    tfs = [(frame, f"marker_{int(i)}", T) for i, T in zip(mm.ids, mm.T)]
    with BagWriter(path, latched_topics=["/markers"]) as w:
        w.tf(stamp, tfs, static=True)
        w.marker_array("/markers", stamp, marker_visuals(mm, frame))
        if localization is not None:
            ok = localization.located
            for t, T in zip(localization.stamps[ok], localization.T_map_cam[ok]):
                w.pose_stamped("/camera_pose", float(t), T, frame_id=frame)
            traj = localization.camera_trajectory()
            if len(traj):
                w.path("/camera_path", float(traj.stamps[-1]), traj, frame_id=frame)
    return Path(path)
