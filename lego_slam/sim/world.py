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

:func:`load_world` reads a file into a :class:`World` (the classes are in
:mod:`lego_slam.sim.worldtypes`, the parser in :mod:`lego_slam.sim.worldfile`).
"""

from __future__ import annotations

import os

from .worldfile import parse_world
from .worldtypes import DICTIONARY_SIZES, MarkerSpec, World

__all__ = ["DICTIONARY_SIZES", "MarkerSpec", "World", "load_world"]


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
    >>> from lego_slam.core import data
    >>> w = load_world(data.path("worlds/room.yaml"))
    >>> w.segments().shape[1], len(w.markers) > 40
    (4, True)
    """
    return parse_world(path)
