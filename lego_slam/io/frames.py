"""The robot's frames from a recording's TF tree: its base frame and where each sensor sits on it.

Robots name their frames differently: the kit's EV3 publishes ``odom →
base_link → laser``, a TurtleBot3 ``odom → base_footprint → base_link →
base_scan``, a student's robot maybe a laser straight under ``base_footprint``.
:func:`base_frame` finds the frame the robot's odometry moves, and
:func:`sensor_mount` composes the static chain from it to a sensor, at any
depth and in any orientation.  A missing link is an error naming both frames,
never an identity in silence.

A laser mounted upside down (its z axis pointing at the floor) sees the room
mirrored: :func:`upright_scans` negates its beam angles and turns the mount
half a turn about the laser's x axis, so that every planar consumer (ICP,
the grid, the pose graph) can keep using ``[x, y, yaw]`` mounts.

Examples
--------
>>> import numpy as np
>>> from lego_slam.io.tf import TFBuffer
>>> tf = TFBuffer()
>>> tf.add_dynamic("odom", "base_footprint", [0.0], np.eye(4)[None])
>>> T = np.eye(4)
>>> T[:3, 3] = [0.0, 0.0, 0.01]
>>> tf.add_static("base_footprint", "base_link", T)
>>> T = np.eye(4)
>>> T[:3, 3] = [-0.032, 0.0, 0.172]
>>> tf.add_static("base_link", "base_scan", T)
>>> base_frame(tf)
'base_footprint'
>>> np.round(sensor_mount(tf, "base_footprint", "base_scan")[:3, 3], 3).tolist()
[-0.032, 0.0, 0.182]
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..core.errors import RecordingError
from .tf import TFBuffer

__all__ = [
    "BASE_NAMES",
    "MAX_TILT_DEG",
    "base_frame",
    "laser_mount",
    "mount_note",
    "robot_scans",
    "sensor_mount",
    "upright_scans",
]

#: base frame names (REP 105) tried when no frame hangs under ``odom``
BASE_NAMES = ("base_link", "base_footprint")
#: a scan plane tilted more than this from the floor is refused (a planar SLAM needs it level)
MAX_TILT_DEG = 30.0
_ODOM_NAMES = ("odom", "/odom")


def _where(tf: TFBuffer) -> str:
    return tf.source or "tf"


def _frames_text(tf: TFBuffer) -> str:
    return ", ".join(tf.frames()) or "(none)"


def base_frame(tf: TFBuffer, requested: str | None = None) -> str | None:
    """The robot's base frame in a recording's TF tree.

    Parameters
    ----------
    tf : TFBuffer
    requested : str, optional
        A frame the user named (``--base-frame``); it must be in the tree
        (unless the tree is empty).

    Returns
    -------
    str or None
        ``requested``; else the frame ``odom`` moves (its only child); else
        ``base_link`` or ``base_footprint``; else the root of a tree that has
        one root.  None when the recording has no TF at all.

    Raises
    ------
    RecordingError
        ``requested`` is not a frame of the tree, or no frame can be told to
        be the base (the message lists the frames).
    """
    frames = tf.frames()
    if requested is not None:
        requested = requested.lstrip("/")
        if frames and requested not in frames:
            raise RecordingError(
                f"{_where(tf)}: base frame {requested!r} is not in the TF tree; frames: {_frames_text(tf)}"
            )
        return requested
    if not frames:
        return None
    edges = tf.edges()
    under_odom = sorted({c for p, c, _, _ in edges if p in _ODOM_NAMES})
    if len(under_odom) == 1:
        return under_odom[0]
    for name in BASE_NAMES:
        if name in frames:
            return name
    roots = sorted(set(frames) - {c for _, c, _, _ in edges})
    if len(roots) == 1 and roots[0] not in ("map", "world", *_ODOM_NAMES):
        return roots[0]
    raise RecordingError(
        f"{_where(tf)}: cannot tell the robot's base frame (no base_link, base_footprint or single "
        f"frame under odom); frames: {_frames_text(tf)}; name it with --base-frame"
    )


def sensor_mount(tf: TFBuffer, base: str, frame: str, what: str = "sensor") -> np.ndarray:
    """``T_base_frame`` (4, 4): the composed static chain from ``base`` to a sensor's ``frame``.

    Raises
    ------
    RecordingError
        ``frame`` is not in the tree, is not connected to ``base``, or is
        connected only through a moving (dynamic) transform.  The message
        names both frames.
    """
    base, frame = base.lstrip("/"), (frame or "").lstrip("/")
    if not frame:
        raise RecordingError(
            f"{_where(tf)}: the {what} messages have no frame_id; cannot place it on {base!r}"
        )
    if frame == base:
        return np.eye(4)
    if frame not in tf.frames():
        raise RecordingError(
            f"{_where(tf)}: no transform from the base frame {base!r} to the {what} frame {frame!r}: "
            f"{frame!r} is not in the TF tree (frames: {_frames_text(tf)}); publish it on /tf_static "
            f"or name the base with --base-frame"
        )
    try:
        return np.asarray(tf.lookup(base, frame), dtype=float)
    except RecordingError as exc:
        raise RecordingError(
            f"{_where(tf)}: no static transform from the base frame {base!r} to the {what} frame "
            f"{frame!r} ({str(exc).split(': ', 1)[-1]})"
        ) from None


def upright_scans(scans, mount: np.ndarray, source: str = "") -> tuple:
    """A scan stream and its mount ``T_base_laser`` turned so that the laser's z axis points up.

    Parameters
    ----------
    scans : ScanStream
    mount : (4, 4) — ``T_base_laser`` as recorded
    source : str — names the recording in errors

    Returns
    -------
    scans : ScanStream
        ``scans`` itself for an upright laser; for one upside down, a copy
        whose beam angles are negated (same beam order and timing).
    mount : (4, 4)
        ``mount``, or ``mount · Rx(π)`` for a laser upside down.

    Raises
    ------
    RecordingError
        The scan plane is tilted more than :data:`MAX_TILT_DEG` from the floor.
    """
    T = np.asarray(mount, dtype=float)
    up = float(T[2, 2])  # z component of the laser's z axis in the base frame
    tilt = float(np.degrees(np.arccos(min(abs(up), 1.0))))
    if tilt > MAX_TILT_DEG:
        raise RecordingError(
            f"{source or 'recording'}: the scan plane of {scans.frame_id!r} is tilted {tilt:.0f}° from the "
            f"floor (more than {MAX_TILT_DEG:g}°); planar SLAM needs a level laser"
        )
    if up > 0:
        return scans, T
    flipped = replace(scans, angles=-np.asarray(scans.angles, dtype=float))
    return flipped, T @ np.diag([1.0, -1.0, -1.0, 1.0])


def laser_mount(rec, scans, base: str | None = None) -> np.ndarray | None:
    """``T_base_laser`` (4, 4): the recording's TF chain from the robot's base frame to the laser.

    The base is ``base`` (``--base-frame``) or :func:`base_frame`'s
    choice (the frame under ``odom``, ``base_link``, ``base_footprint``); the chain may be
    of any depth and orientation.  None only for a recording without any TF (CARMEN and
    BreezySLAM logs, a bag without ``/tf``): its scans are taken in the base frame
    (:func:`mount_note` says so).

    Raises
    ------
    RecordingError
        The recording has TF but no static chain from the base to the laser's frame
        (the message names both frames).
    """
    try:
        chosen = base_frame(rec.tf, base)
        if chosen is None:
            return None
        return sensor_mount(rec.tf, chosen, scans.frame_id, what=f"laser ({scans.topic})")
    except RecordingError as exc:
        msg = str(exc)
        if not rec.tf.source and msg.startswith("tf: "):
            msg = f"{rec.path.name}: {msg[4:]}"
        raise RecordingError(msg) from None


def mount_note(rec, scans, base: str | None = None) -> str | None:
    """A sentence for the user when a bag has no TF to place its laser (the mount is identity), else None."""
    if len(rec.tf) or base is not None or rec.format not in ("ros1", "ros2"):
        return None
    return (
        f"{rec.path.name} has no TF: the laser frame {scans.frame_id or '(unnamed)'!r} of {scans.topic} is "
        "taken as the robot's base frame (mount = identity)"
    )


def robot_scans(rec, scans, base: str | None = None):
    """``(scans, mount)`` ready for the planar pipeline: a laser upside down is turned upright.

    ``mount`` is :func:`laser_mount`'s (None without TF); see
    :func:`upright_scans`.
    """
    mount = laser_mount(rec, scans, base)
    if mount is None:
        return scans, None
    return upright_scans(scans, mount, source=rec.path.name)
