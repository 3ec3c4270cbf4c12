"""Write ROS 2 bags (mcap by default, sqlite3 on request) with rosbags' Jazzy typestore.

The bag folder is written atomically: messages go to a temporary sibling
folder which replaces ``path`` only when the writer closes without error.
Every ``stamp`` is float seconds; it becomes both the header stamp and the
bag's log time (unless ``raw(..., log_time=...)`` says otherwise).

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
from pathlib import Path

import numpy as np

from .. import geometry as geo
from ..atomic import atomic_path
from ..errors import RecordingError
from .types import CameraInfo

_INF_TIME = (2147483647, 4294967295)  # how ROS 2 writes an infinite QoS duration


def stamp_to_ns(stamp: float) -> int:
    """Float seconds → integer nanoseconds (rounded to the nearest ns)."""
    return int(round(float(stamp) * 1e9))


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _qos(*, transient_local: bool):
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    inf = QosTime(*_INF_TIME)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=1 if transient_local else 10,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=inf,
        lifespan=inf,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=inf,
        avoid_ros_namespace_conventions=False,
    )


_MARKER_TYPES = {
    "arrow": 0,
    "cube": 1,
    "sphere": 2,
    "cylinder": 3,
    "line_strip": 4,
    "line_list": 5,
    "cube_list": 6,
    "sphere_list": 7,
    "points": 8,
    "text": 9,
    "mesh": 10,
    "triangle_list": 11,
}


class BagWriter:
    """Write a ROS 2 bag folder.

    Parameters
    ----------
    path : path
        Bag folder to create (replaced atomically if it exists).
    storage : {"mcap", "sqlite3"}

    Use as a context manager (or call :meth:`open` / :meth:`close`).
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = "mcap") -> None:
        if storage not in ("mcap", "sqlite3"):
            raise RecordingError(
                f"{Path(path).name}: unknown bag storage {storage!r} (use 'mcap' or 'sqlite3')"
            )
        self.target = Path(path)
        self.storage = storage
        self._stack: contextlib.ExitStack | None = None
        self._writer = None
        self._conns: dict[str, object] = {}
        self._types: dict[str, str] = {}
        self.ts = _typestore()
        self.counts: dict[str, int] = {}

    # ------------------------------------------------------------- lifecycle
    def open(self) -> BagWriter:
        from rosbags.rosbag2 import StoragePlugin, Writer

        if self._writer is not None:
            raise RecordingError(f"{self.target.name}: BagWriter is already open")
        stack = contextlib.ExitStack()
        tmp = stack.enter_context(atomic_path(self.target, directory=True))
        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(tmp, version=8, storage_plugin=plugin)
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

    # ---------------------------------------------------------------- helpers
    def _conn(self, topic: str, msgtype: str):
        if self._writer is None:
            raise RecordingError(f"{self.target.name}: BagWriter is not open (use it in a with block)")
        conn = self._conns.get(topic)
        if conn is None:
            if msgtype not in self.ts.types:
                raise RecordingError(
                    f"{self.target.name}: message type {msgtype!r} is not in the Jazzy typestore"
                )
            qos = [_qos(transient_local=topic == "/tf_static")]
            conn = self._writer.add_connection(topic, msgtype, typestore=self.ts, offered_qos_profiles=qos)
            self._conns[topic] = conn
            self._types[topic] = msgtype
        elif self._types[topic] != msgtype:
            raise RecordingError(
                f"{self.target.name}: topic {topic!r} already has type {self._types[topic]}, not {msgtype}"
            )
        return conn

    def _time(self, stamp: float):
        ns = stamp_to_ns(stamp)
        return self.ts.types["builtin_interfaces/msg/Time"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
        )

    def _header(self, stamp: float, frame_id: str):
        return self.ts.types["std_msgs/msg/Header"](stamp=self._time(stamp), frame_id=frame_id)

    def _vec3(self, v):
        v = np.asarray(v, dtype=float).reshape(3)
        return self.ts.types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _quat(self, q):
        q = np.asarray(q, dtype=float).reshape(4)
        return self.ts.types["geometry_msgs/msg/Quaternion"](
            x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
        )

    def _pose(self, T):
        p, q = geo.pos_quat_from_transform(np.asarray(T, dtype=float).reshape(4, 4))
        point = self.ts.types["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))
        return self.ts.types["geometry_msgs/msg/Pose"](position=point, orientation=self._quat(q))

    @staticmethod
    def _cov(c, n: int) -> np.ndarray:
        if c is None:
            return np.zeros(n * n, dtype=np.float64)
        c = np.asarray(c, dtype=np.float64).reshape(-1)
        if c.size != n * n:
            raise RecordingError(f"covariance must have {n * n} values, got {c.size}")
        return c.copy()

    def _write(self, topic: str, msgtype: str, stamp: float, msg, log_time: float | None = None) -> None:
        conn = self._conn(topic, msgtype)
        try:
            data = self.ts.serialize_cdr(msg, msgtype)
        except Exception as exc:  # rosbags raises several types for a malformed message
            raise RecordingError(
                f"{self.target.name}: cannot serialise a {msgtype} for {topic!r}: {exc}"
            ) from None
        self._writer.write(conn, stamp_to_ns(stamp if log_time is None else log_time), data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    # --------------------------------------------------------------- messages
    def scan(
        self,
        topic: str,
        stamp: float,
        ranges,
        *,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        frame_id: str = "laser",
        time_increment: float = 0.0,
        scan_time: float = 0.0,
        intensities=None,
    ) -> None:
        """``sensor_msgs/LaserScan``: ``ranges`` ``(B,)`` metres (NaN/inf kept as given)."""
        r = np.asarray(ranges, dtype=np.float32).reshape(-1)
        inten = (
            np.zeros(0, np.float32)
            if intensities is None
            else np.asarray(intensities, np.float32).reshape(-1)
        )
        msg = self.ts.types["sensor_msgs/msg/LaserScan"](
            header=self._header(stamp, frame_id),
            angle_min=float(angle_min),
            angle_max=float(angle_min + (len(r) - 1) * angle_increment),
            angle_increment=float(angle_increment),
            time_increment=float(time_increment),
            scan_time=float(scan_time),
            range_min=float(range_min),
            range_max=float(range_max),
            ranges=r,
            intensities=inten,
        )
        self._write(topic, "sensor_msgs/msg/LaserScan", stamp, msg)

    def odometry(
        self,
        topic: str,
        stamp: float,
        pose_xyyaw,
        velocity_vxvywz,
        *,
        frame_id: str = "odom",
        child_frame_id: str = "base_link",
        pose_covariance=None,
        twist_covariance=None,
    ) -> None:
        """``nav_msgs/Odometry`` of a planar pose ``[x, y, yaw]`` and twist ``[vx, vy, wz]`` (child frame)."""
        T = geo.transform_from_se2(np.asarray(pose_xyyaw, dtype=float).reshape(3))
        v = np.asarray(velocity_vxvywz, dtype=float).reshape(3)
        t = self.ts.types
        twist = t["geometry_msgs/msg/Twist"](
            linear=self._vec3([v[0], v[1], 0.0]), angular=self._vec3([0.0, 0.0, v[2]])
        )
        msg = t["nav_msgs/msg/Odometry"](
            header=self._header(stamp, frame_id),
            child_frame_id=child_frame_id,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=self._pose(T), covariance=self._cov(pose_covariance, 6)
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist, covariance=self._cov(twist_covariance, 6)
            ),
        )
        self._write(topic, "nav_msgs/msg/Odometry", stamp, msg)

    def joint_states(self, topic: str, stamp: float, names, positions, velocities=None, efforts=None) -> None:
        """``sensor_msgs/JointState``: ``positions`` ``(J,)`` radians (velocities rad/s, efforts N·m)."""

        def arr(x):
            return np.zeros(0) if x is None else np.asarray(x, dtype=np.float64).reshape(-1).copy()

        names = [str(n) for n in names]
        pos = arr(positions)
        if len(pos) != len(names):
            raise RecordingError(f"{self.target.name}: {len(names)} joint names but {len(pos)} positions")
        msg = self.ts.types["sensor_msgs/msg/JointState"](
            header=self._header(stamp, ""),
            name=names,
            position=pos,
            velocity=arr(velocities),
            effort=arr(efforts),
        )
        self._write(topic, "sensor_msgs/msg/JointState", stamp, msg)

    def imu(
        self,
        topic: str,
        stamp: float,
        *,
        orientation=None,
        angular_velocity,
        linear_acceleration,
        frame_id: str = "imu_link",
        orientation_covariance=None,
        angular_velocity_covariance=None,
        linear_acceleration_covariance=None,
    ) -> None:
        """``sensor_msgs/Imu``; ``orientation=None`` writes covariance[0] = -1 ("no orientation")."""
        oc = self._cov(orientation_covariance, 3)
        if orientation is None:
            orientation = [0.0, 0.0, 0.0, 1.0]
            oc = np.zeros(9)
            oc[0] = -1.0
        msg = self.ts.types["sensor_msgs/msg/Imu"](
            header=self._header(stamp, frame_id),
            orientation=self._quat(orientation),
            orientation_covariance=oc,
            angular_velocity=self._vec3(angular_velocity),
            angular_velocity_covariance=self._cov(angular_velocity_covariance, 3),
            linear_acceleration=self._vec3(linear_acceleration),
            linear_acceleration_covariance=self._cov(linear_acceleration_covariance, 3),
        )
        self._write(topic, "sensor_msgs/msg/Imu", stamp, msg)

    def tf(self, stamp: float, transforms, *, static: bool = False) -> None:
        """``tf2_msgs/TFMessage`` on ``/tf`` (or ``/tf_static``): ``transforms`` = ``[(parent, child, T_parent_child 4x4)]``."""
        t = self.ts.types
        items = []
        for parent, child, T in transforms:
            p, q = geo.pos_quat_from_transform(np.asarray(T, dtype=float).reshape(4, 4))
            items.append(
                t["geometry_msgs/msg/TransformStamped"](
                    header=self._header(stamp, parent),
                    child_frame_id=child,
                    transform=t["geometry_msgs/msg/Transform"](
                        translation=self._vec3(p), rotation=self._quat(q)
                    ),
                )
            )
        msg = t["tf2_msgs/msg/TFMessage"](transforms=items)
        self._write("/tf_static" if static else "/tf", "tf2_msgs/msg/TFMessage", stamp, msg)

    def compressed_image(
        self,
        topic: str,
        stamp: float,
        data: bytes,
        *,
        format: str = "jpeg",
        frame_id: str = "camera_color_optical_frame",
    ) -> None:
        """``sensor_msgs/CompressedImage`` holding already-encoded ``data`` (JPEG/PNG bytes)."""
        msg = self.ts.types["sensor_msgs/msg/CompressedImage"](
            header=self._header(stamp, frame_id),
            format=format,
            data=np.frombuffer(bytes(data), dtype=np.uint8).copy(),
        )
        self._write(topic, "sensor_msgs/msg/CompressedImage", stamp, msg)

    def image(
        self,
        topic: str,
        stamp: float,
        array,
        *,
        encoding: str = "bgr8",
        frame_id: str = "camera_color_optical_frame",
    ) -> None:
        """``sensor_msgs/Image`` from ``array`` ``(H, W)`` or ``(H, W, C)`` (uint8, uint16 or float32)."""
        a = np.ascontiguousarray(array)
        if a.ndim not in (2, 3):
            raise RecordingError(
                f"{self.target.name}: image for {topic!r} must be (H, W) or (H, W, C), got {a.shape}"
            )
        h, w = a.shape[:2]
        data = a.view(np.uint8).reshape(-1)
        msg = self.ts.types["sensor_msgs/msg/Image"](
            header=self._header(stamp, frame_id),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=a.strides[0],
            data=data.copy(),
        )
        self._write(topic, "sensor_msgs/msg/Image", stamp, msg)

    def camera_info(self, topic: str, stamp: float, info: CameraInfo) -> None:
        """``sensor_msgs/CameraInfo`` from a :class:`~lego_slam.io.types.CameraInfo`."""
        t = self.ts.types
        K = np.asarray(info.K, dtype=float).reshape(3, 3)
        P = (
            np.hstack([K, np.zeros((3, 1))])
            if info.P is None
            else np.asarray(info.P, dtype=float).reshape(3, 4)
        )
        msg = t["sensor_msgs/msg/CameraInfo"](
            header=self._header(stamp, info.frame_id),
            height=int(info.height),
            width=int(info.width),
            distortion_model=info.distortion_model,
            d=np.asarray(info.D, dtype=np.float64).reshape(-1).copy(),
            k=K.reshape(-1).copy(),
            r=np.asarray(info.R, dtype=float).reshape(-1).copy(),
            p=P.reshape(-1).copy(),
            binning_x=0,
            binning_y=0,
            roi=t["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )
        self._write(topic, "sensor_msgs/msg/CameraInfo", stamp, msg)

    def pose_stamped(self, topic: str, stamp: float, T_4x4, *, frame_id: str = "map") -> None:
        """``geometry_msgs/PoseStamped`` of the pose ``T_4x4`` in ``frame_id``."""
        msg = self.ts.types["geometry_msgs/msg/PoseStamped"](
            header=self._header(stamp, frame_id), pose=self._pose(T_4x4)
        )
        self._write(topic, "geometry_msgs/msg/PoseStamped", stamp, msg)

    def occupancy_grid(
        self,
        topic: str,
        stamp: float,
        data_int8_HxW,
        *,
        resolution: float,
        origin_xyyaw,
        frame_id: str = "map",
    ) -> None:
        """``nav_msgs/OccupancyGrid``: ``data`` ``(H, W)`` int8 (-1 unknown, 0..100), row 0 at the origin's y."""
        g = np.asarray(data_int8_HxW)
        if g.ndim != 2:
            raise RecordingError(
                f"{self.target.name}: occupancy grid for {topic!r} must be 2-D, got {g.shape}"
            )
        t = self.ts.types
        info = t["nav_msgs/msg/MapMetaData"](
            map_load_time=self._time(stamp),
            resolution=float(resolution),
            width=int(g.shape[1]),
            height=int(g.shape[0]),
            origin=self._pose(geo.transform_from_se2(np.asarray(origin_xyyaw, dtype=float).reshape(3))),
        )
        msg = t["nav_msgs/msg/OccupancyGrid"](
            header=self._header(stamp, frame_id), info=info, data=g.astype(np.int8).reshape(-1).copy()
        )
        self._write(topic, "nav_msgs/msg/OccupancyGrid", stamp, msg)

    def path(self, topic: str, stamp: float, traj, *, frame_id: str = "map") -> None:
        """``nav_msgs/Path`` of a :class:`~lego_slam.trajectory.Trajectory` (one PoseStamped per pose)."""
        t = self.ts.types
        T = traj.matrices
        poses = [
            t["geometry_msgs/msg/PoseStamped"](header=self._header(float(s), frame_id), pose=self._pose(T[i]))
            for i, s in enumerate(traj.stamps)
        ]
        msg = t["nav_msgs/msg/Path"](header=self._header(stamp, frame_id), poses=poses)
        self._write(topic, "nav_msgs/msg/Path", stamp, msg)

    def marker_array(self, topic: str, stamp: float, markers) -> None:
        """``visualization_msgs/MarkerArray`` from a list of dicts.

        Keys of each dict (all optional but ``type``): ``type`` (name as in
        ``"cube"``, ``"sphere"``, ``"arrow"``, ``"line_strip"``, ``"points"``,
        ``"text"``, ... or the integer), ``id`` (int, default the list index),
        ``ns`` (str), ``action`` (0 add, 2 delete, 3 delete all), ``frame_id``
        (default ``"map"``), ``pose`` (4×4 transform), ``scale`` (3,),
        ``color`` (r, g, b, a in 0..1), ``points`` ``(K, 3)`` metres,
        ``text`` (str), ``lifetime`` (seconds, 0 = forever).
        """
        t = self.ts.types
        items = []
        for i, m in enumerate(markers):
            mtype = m.get("type", "sphere")
            mtype = _MARKER_TYPES[mtype] if isinstance(mtype, str) else int(mtype)
            c = [float(x) for x in m.get("color", (1.0, 0.0, 0.0, 1.0))]
            pts = np.asarray(m.get("points", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
            life = stamp_to_ns(m.get("lifetime", 0.0))
            items.append(
                t["visualization_msgs/msg/Marker"](
                    header=self._header(stamp, m.get("frame_id", "map")),
                    ns=str(m.get("ns", "")),
                    id=int(m.get("id", i)),
                    type=mtype,
                    action=int(m.get("action", 0)),
                    pose=self._pose(m.get("pose", np.eye(4))),
                    scale=self._vec3(m.get("scale", (0.1, 0.1, 0.1))),
                    color=t["std_msgs/msg/ColorRGBA"](r=c[0], g=c[1], b=c[2], a=c[3]),
                    lifetime=t["builtin_interfaces/msg/Duration"](
                        sec=life // 1_000_000_000, nanosec=life % 1_000_000_000
                    ),
                    frame_locked=False,
                    points=[t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]) for p in pts.tolist()],
                    colors=[],
                    texture_resource="",
                    texture=t["sensor_msgs/msg/CompressedImage"](
                        header=self._header(0.0, ""), format="", data=np.zeros(0, np.uint8)
                    ),
                    uv_coordinates=[],
                    text=str(m.get("text", "")),
                    mesh_resource="",
                    mesh_file=t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
                    mesh_use_embedded_materials=False,
                )
            )
        msg = t["visualization_msgs/msg/MarkerArray"](markers=items)
        self._write(topic, "visualization_msgs/msg/MarkerArray", stamp, msg)

    def raw(self, topic: str, msgtype: str, stamp: float, msg, log_time: float | None = None) -> None:
        """Write any message object of the Jazzy typestore (``self.ts.types[msgtype](...)``)."""
        self._write(topic, msgtype, stamp, msg, log_time)
