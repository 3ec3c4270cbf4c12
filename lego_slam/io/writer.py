"""Write ROS 2 bags (mcap by default, sqlite3 on request) with rosbags' Jazzy typestore.

The bag folder is written atomically: messages go to a temporary sibling
folder which replaces ``path`` only when the writer closes without error.
Every ``stamp`` is float seconds; it becomes both the header stamp and the
bag's log time (unless ``raw(..., log_time=...)`` says otherwise).
The metadata is rosbag2's version 9, as Jazzy's ``ros2 bag record`` writes it
(:data:`METADATA_VERSION`), with the kit's version under ``custom_data``.
``/tf_static`` is recorded with transient-local QoS, like ``ros2 bag record``;
so is every topic named in ``latched_topics`` (e.g. a ``/map`` published once,
latched like ``map_server``'s), so that a player that starts late still gets it.
Messages are built by :class:`lego_slam.io.rosmsg.MessageFactory`.

Examples
--------
>>> import tempfile, pathlib, numpy as np
>>> out = pathlib.Path(tempfile.mkdtemp()) / "tiny"
>>> with BagWriter(out) as w:
...     w.scan("/scan", 1.5, np.ones(5), angle_min=-1.0, angle_increment=0.5,
...            range_min=0.02, range_max=5.6)
>>> from lego_slam.io import open_recording
>>> open_recording(out).scan().ranges.tolist()
[[1.0, 1.0, 1.0, 1.0, 1.0]]
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable
from pathlib import Path

from .. import __version__
from ..core.atomic import atomic_path
from ..core.errors import RecordingError
from .rosmsg import MessageFactory, recorded_qos, stamp_to_ns
from .types import CameraInfo

__all__ = ["METADATA_VERSION", "BagWriter", "stamp_to_ns"]

#: ``metadata.yaml`` format of the bags written, Jazzy's: version 9 stores each topic's
#: ``offered_qos_profiles`` as a YAML list with named policies (``transient_local``) where version 8
#: held a string of numbered ones; ``ros_distro`` and ``custom_data`` (here the kit's version) are kept
METADATA_VERSION = 9


class BagWriter:
    """Write a ROS 2 bag folder.

    Parameters
    ----------
    path : path
        Bag folder to create.  An existing bag folder there is replaced
        atomically; any other existing file or folder is refused.
    storage : {"mcap", "sqlite3"}
    latched_topics : iterable of str, optional
        Topics recorded with transient-local (latched) durability QoS, in
        addition to ``/tf_static``; the others are volatile.

    Use as a context manager (or call :meth:`open` / :meth:`close`).  An
    exception inside the ``with`` block discards everything written.

    Attributes
    ----------
    counts : dict
        Messages written per topic.
    latched : frozenset of str
        The topics recorded with transient-local QoS (always ``/tf_static``).
    ts : rosbags Typestore
        The Jazzy typestore (``w.ts.types[...]`` builds messages for :meth:`raw`).
    """

    def __init__(
        self, path: str | os.PathLike[str], storage: str = "mcap", *, latched_topics: Iterable[str] = ()
    ) -> None:
        if storage not in ("mcap", "sqlite3"):
            raise RecordingError(
                f"{Path(path).name}: unknown bag storage {storage!r} (use 'mcap' or 'sqlite3')"
            )
        latched = (latched_topics,) if isinstance(latched_topics, str) else tuple(latched_topics)
        bad = [t for t in latched if not (isinstance(t, str) and t)]
        if bad:
            raise RecordingError(f"{Path(path).name}: latched_topics must be topic names, got {bad!r}")
        self.target = Path(path)
        self.storage = storage
        self.latched = frozenset({"/tf_static", *latched})
        self.msg = MessageFactory()
        self.ts = self.msg.ts
        self.counts: dict[str, int] = {}
        self._stack: contextlib.ExitStack | None = None
        self._writer = None
        self._conns: dict[str, object] = {}
        self._types: dict[str, str] = {}

    # ------------------------------------------------------------- lifecycle
    def open(self) -> BagWriter:
        """Start writing into a temporary folder beside ``path``."""
        from rosbags.rosbag2 import StoragePlugin, Writer  # rosbags: slow to import

        if self._writer is not None:
            raise RecordingError(f"{self.target.name}: BagWriter is already open")
        t = self.target
        if t.exists() and not (t.is_dir() and (t / "metadata.yaml").is_file()):
            what = "a file" if not t.is_dir() else "a folder that is not a ROS 2 bag (no metadata.yaml)"
            raise RecordingError(f"{t}: refusing to replace {what} with a bag; choose another path")
        stack = contextlib.ExitStack()
        tmp = stack.enter_context(atomic_path(self.target, directory=True))
        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(tmp, version=METADATA_VERSION, storage_plugin=plugin)
        writer.set_custom_data("lego_slam.version", __version__)
        writer.open()
        self._stack, self._writer = stack, writer
        return self

    def close(self) -> None:
        """Finish the bag and move it onto ``path``."""
        if self._writer is None:
            return
        writer, stack = self._writer, self._stack
        self._writer = self._stack = None
        try:
            writer.close()
        except BaseException as exc:
            stack.__exit__(type(exc), exc, exc.__traceback__)
            raise
        stack.close()

    def abort(self, exc: BaseException | None = None) -> None:
        """Discard everything written; ``path`` is left as it was."""
        if self._writer is None:
            return
        writer, stack = self._writer, self._stack
        self._writer = self._stack = None
        with contextlib.suppress(Exception):
            writer.close()
        err = exc or RecordingError(f"{self.target.name}: bag writing aborted")
        with contextlib.suppress(BaseException):
            stack.__exit__(type(err), err, err.__traceback__)

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is None:
            self.close()
        else:
            self.abort(exc)

    # ---------------------------------------------------------------- writing
    def _conn(self, topic: str, msgtype: str):
        if self._writer is None:
            raise RecordingError(f"{self.target.name}: BagWriter is not open (use it in a with block)")
        conn = self._conns.get(topic)
        if conn is None:
            if msgtype not in self.ts.types:
                raise RecordingError(
                    f"{self.target.name}: message type {msgtype!r} is not in the Jazzy typestore"
                )
            qos = [recorded_qos(transient_local=topic in self.latched)]
            conn = self._writer.add_connection(topic, msgtype, typestore=self.ts, offered_qos_profiles=qos)
            self._conns[topic] = conn
            self._types[topic] = msgtype
        elif self._types[topic] != msgtype:
            raise RecordingError(
                f"{self.target.name}: topic {topic!r} already has type {self._types[topic]}, not {msgtype}"
            )
        return conn

    def _write(self, topic: str, stamp: float, msg, log_time: float | None = None) -> None:
        msgtype = msg.__msgtype__
        conn = self._conn(topic, msgtype)
        try:
            data = self.ts.serialize_cdr(msg, msgtype)
        except Exception as exc:  # rosbags raises several types for a malformed message
            raise RecordingError(
                f"{self.target.name}: cannot serialise a {msgtype} for {topic!r}: {exc}"
            ) from None
        self._writer.write(conn, stamp_to_ns(stamp if log_time is None else log_time), data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _build(self, what: str, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except RecordingError as exc:
            raise RecordingError(f"{self.target.name}: {what}: {exc}") from None

    # --------------------------------------------------------------- messages
    def scan(self, topic: str, stamp: float, ranges, *, angle_min: float, angle_increment: float,
             range_min: float, range_max: float, frame_id: str = "laser", time_increment: float = 0.0,
             scan_time: float = 0.0, intensities=None) -> None:  # fmt: skip
        """``sensor_msgs/LaserScan``: ``ranges`` ``(B,)`` metres (NaN/inf/0 kept as given), angles radians."""
        msg = self.msg.laser_scan(
            stamp, ranges, angle_min=angle_min, angle_increment=angle_increment, range_min=range_min,
            range_max=range_max, frame_id=frame_id, time_increment=time_increment, scan_time=scan_time,
            intensities=intensities,
        )  # fmt: skip
        self._write(topic, stamp, msg)

    def odometry(self, topic: str, stamp: float, pose_xyyaw, velocity_vxvywz, *, frame_id: str = "odom",
                 child_frame_id: str = "base_link", pose_covariance=None, twist_covariance=None) -> None:  # fmt: skip
        """``nav_msgs/Odometry``: planar pose ``[x, y, yaw]`` in ``frame_id``, twist ``[vx, vy, wz]`` in the child frame."""
        msg = self._build(
            topic, self.msg.odometry, stamp, pose_xyyaw, velocity_vxvywz, frame_id=frame_id,
            child_frame_id=child_frame_id, pose_covariance=pose_covariance, twist_covariance=twist_covariance,
        )  # fmt: skip
        self._write(topic, stamp, msg)

    def joint_states(self, topic: str, stamp: float, names, positions, velocities=None, efforts=None) -> None:
        """``sensor_msgs/JointState``: ``positions`` ``(J,)`` radians (velocities rad/s, efforts N·m)."""
        self._write(
            topic,
            stamp,
            self._build(topic, self.msg.joint_state, stamp, names, positions, velocities, efforts),
        )

    def imu(self, topic: str, stamp: float, *, orientation=None, angular_velocity, linear_acceleration,
            frame_id: str = "imu_link", orientation_covariance=None, angular_velocity_covariance=None,
            linear_acceleration_covariance=None) -> None:  # fmt: skip
        """``sensor_msgs/Imu`` (rad/s, m/s²); ``orientation=None`` writes covariance[0] = -1 ("no orientation")."""
        msg = self._build(
            topic, self.msg.imu, stamp, orientation=orientation, angular_velocity=angular_velocity,
            linear_acceleration=linear_acceleration, frame_id=frame_id,
            orientation_covariance=orientation_covariance, angular_velocity_covariance=angular_velocity_covariance,
            linear_acceleration_covariance=linear_acceleration_covariance,
        )  # fmt: skip
        self._write(topic, stamp, msg)

    def tf(self, stamp: float, transforms, *, static: bool = False) -> None:
        """``tf2_msgs/TFMessage`` on ``/tf`` (``/tf_static`` if static): ``[(parent, child, T_parent_child 4×4)]``."""
        self._write("/tf_static" if static else "/tf", stamp, self.msg.tf_message(stamp, transforms))

    def compressed_image(self, topic: str, stamp: float, data: bytes, *, format: str = "jpeg",
                         frame_id: str = "camera_color_optical_frame") -> None:  # fmt: skip
        """``sensor_msgs/CompressedImage`` holding already-encoded ``data`` (JPEG/PNG bytes)."""
        self._write(topic, stamp, self.msg.compressed_image(stamp, data, format=format, frame_id=frame_id))

    def image(self, topic: str, stamp: float, array, *, encoding: str = "bgr8",
              frame_id: str = "camera_color_optical_frame") -> None:  # fmt: skip
        """``sensor_msgs/Image`` from ``array`` ``(H, W)`` or ``(H, W, C)`` (uint8, uint16 or float32)."""
        self._write(
            topic,
            stamp,
            self._build(topic, self.msg.image, stamp, array, encoding=encoding, frame_id=frame_id),
        )

    def camera_info(self, topic: str, stamp: float, info: CameraInfo) -> None:
        """``sensor_msgs/CameraInfo`` from a :class:`~lego_slam.io.types.CameraInfo` (P = [K | 0] if unset)."""
        self._write(topic, stamp, self.msg.camera_info(stamp, info))

    def pose_stamped(self, topic: str, stamp: float, T_4x4, *, frame_id: str = "map") -> None:
        """``geometry_msgs/PoseStamped`` of the pose ``T_4x4`` (child in ``frame_id``)."""
        self._write(topic, stamp, self.msg.pose_stamped(stamp, T_4x4, frame_id=frame_id))

    def occupancy_grid(self, topic: str, stamp: float, data_int8_HxW, *, resolution: float, origin_xyyaw,
                       frame_id: str = "map") -> None:  # fmt: skip
        """``nav_msgs/OccupancyGrid``: ``(H, W)`` int8 (-1 unknown, 0..100), row 0 at the origin, metres/cell."""
        msg = self._build(
            topic, self.msg.occupancy_grid, stamp, data_int8_HxW, resolution=resolution,
            origin_xyyaw=origin_xyyaw, frame_id=frame_id,
        )  # fmt: skip
        self._write(topic, stamp, msg)

    def path(self, topic: str, stamp: float, traj, *, frame_id: str = "map") -> None:
        """``nav_msgs/Path`` of a :class:`~lego_slam.core.trajectory.Trajectory` (one PoseStamped per pose)."""
        self._write(topic, stamp, self.msg.path(stamp, traj, frame_id=frame_id))

    def marker_array(self, topic: str, stamp: float, markers) -> None:
        """``visualization_msgs/MarkerArray`` from a list of dicts.

        Keys of each dict (all optional): ``type`` (``"cube"``, ``"sphere"``,
        ``"arrow"``, ``"cylinder"``, ``"line_strip"``, ``"line_list"``,
        ``"points"``, ``"text"``, ... or the integer; default sphere), ``id``
        (default: the list index), ``ns``, ``action`` (0 add, 2 delete,
        3 delete all), ``frame_id`` (default ``"map"``), ``pose`` (4×4),
        ``scale`` (3,) metres, ``color`` (r, g, b, a in 0..1), ``points``
        ``(K, 3)`` metres, ``text``, ``lifetime`` (seconds, 0 = forever).
        """
        self._write(topic, stamp, self._build(topic, self.msg.marker_array, stamp, markers))

    def raw(self, topic: str, msgtype: str, stamp: float, msg, log_time: float | None = None) -> None:
        """Write any message object of the Jazzy typestore (build it with ``w.ts.types[msgtype](...)``)."""
        if getattr(msg, "__msgtype__", msgtype) != msgtype:
            raise RecordingError(f"{self.target.name}: message is a {msg.__msgtype__}, not a {msgtype}")
        self._write(topic, stamp, msg, log_time)
