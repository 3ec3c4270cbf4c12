"""Deserialised ROS messages (rosbags objects, ROS 1 or ROS 2) → numpy streams.

One accumulator per message kind collects the messages of one topic and
turns them into a typed stream of :mod:`lego_slam.io.types`.  Field names
are those of ROS 2 (rosbags maps ROS 1 ``time`` to ``sec``/``nanosec``).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..core import geometry as geo
from ..core.errors import RecordingError
from ..core.trajectory import Trajectory
from .types import CameraInfo, ImuStream, JointStateStream, OdometryStream, ScanStream


def stamp_of(header, log_time_ns: int) -> float:
    """Header stamp in seconds; the log time when the header stamp is zero."""
    s = header.stamp
    if s.sec == 0 and s.nanosec == 0:
        return log_time_ns * 1e-9
    return s.sec + s.nanosec * 1e-9


class ScanAccumulator:
    """``sensor_msgs/LaserScan`` → :class:`ScanStream` (one beam layout per topic)."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.stamps: list[float] = []
        self.ranges: list[np.ndarray] = []
        self.intens: list[np.ndarray] = []
        self.layout: tuple | None = None
        self.skipped = Counter()
        self.first = None

    def add(self, msg, log_time_ns: int) -> None:
        n = len(msg.ranges)
        layout = (n, float(msg.angle_min), float(msg.angle_increment))
        if self.layout is None:
            self.layout = layout
            self.first = msg
        elif layout != self.layout:
            self.skipped[n] += 1
            return
        self.stamps.append(stamp_of(msg.header, log_time_ns))
        self.ranges.append(np.asarray(msg.ranges, dtype=np.float32))
        if len(msg.intensities) == n:
            self.intens.append(np.asarray(msg.intensities, dtype=np.float32))

    def add_arrays(
        self, stamp: float, layout: tuple, ranges: np.ndarray, intens: np.ndarray | None, extra: tuple
    ):
        """Fast path: fields already parsed. ``extra`` = (time_increment, scan_time, range_min, range_max, frame_id)."""
        if self.layout is None:
            self.layout = layout
            self.first = extra
        elif layout != self.layout:
            self.skipped[layout[0]] += 1
            return
        self.stamps.append(stamp)
        self.ranges.append(ranges)
        if intens is not None and len(intens) == layout[0]:
            self.intens.append(intens)

    def warnings(self) -> list[str]:
        if not self.skipped:
            return []
        n = self.layout[0] if self.layout else 0
        return [
            f"{self.topic}: skipped {sum(self.skipped.values())} scans whose beam layout differs from the first "
            f"({n} beams); beam counts seen: {dict(self.skipped)}"
        ]

    def stream(self) -> ScanStream | None:
        if self.layout is None:
            return None
        n, amin, inc = self.layout
        f = self.first
        if isinstance(f, tuple):
            tinc, stime, rmin, rmax, frame = f
        else:
            tinc, stime = float(f.time_increment), float(f.scan_time)
            rmin, rmax, frame = float(f.range_min), float(f.range_max), f.header.frame_id
        ranges = np.vstack(self.ranges) if self.ranges else np.zeros((0, n), np.float32)
        intens = np.vstack(self.intens) if self.intens and len(self.intens) == len(self.ranges) else None
        return ScanStream(
            stamps=np.asarray(self.stamps, dtype=np.float64),
            ranges=ranges.reshape(-1, n),
            angles=amin + np.arange(n) * inc,
            range_min=rmin,
            range_max=rmax,
            frame_id=frame.lstrip("/"),
            topic=self.topic,
            intensities=intens,
            time_increment=tinc,
            scan_time=stime,
        )


class OdomAccumulator:
    """``nav_msgs/Odometry`` → :class:`OdometryStream` (planar pose + 3D height)."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.rows: list[tuple] = []
        self.frames = ("odom", "base_link")

    def add(self, msg, log_time_ns: int) -> None:
        if not self.rows:
            self.frames = (msg.header.frame_id.lstrip("/"), msg.child_frame_id.lstrip("/"))
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        tw = msg.twist.twist
        self.rows.append(
            (
                stamp_of(msg.header, log_time_ns),
                p.x,
                p.y,
                p.z,
                q.x,
                q.y,
                q.z,
                q.w,
                tw.linear.x,
                tw.linear.y,
                tw.angular.z,
            )
        )

    def stream(self) -> OdometryStream:
        a = np.asarray(self.rows, dtype=np.float64).reshape(-1, 11)
        yaw = geo.yaw_from_quat(a[:, 4:8]) if len(a) else np.zeros(0)
        return OdometryStream(
            stamps=a[:, 0].copy(),
            poses=np.column_stack([a[:, 1], a[:, 2], yaw]),
            velocities=a[:, 8:11].copy(),
            frame_id=self.frames[0],
            child_frame_id=self.frames[1],
            topic=self.topic,
            z=a[:, 3].copy(),
        )


class JointAccumulator:
    """``sensor_msgs/JointState`` → :class:`JointStateStream` (columns by joint name)."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.names: list[str] = []
        self.stamps: list[float] = []
        self.pos: list[dict] = []
        self.vel: list[dict] = []

    def add(self, msg, log_time_ns: int) -> None:
        names = list(msg.name)
        for n in names:
            if n not in self.names:
                self.names.append(n)
        self.stamps.append(stamp_of(msg.header, log_time_ns))
        self.pos.append(dict(zip(names, np.asarray(msg.position, float).tolist())))
        vel = np.asarray(msg.velocity, float).tolist()
        self.vel.append(dict(zip(names, vel)) if len(vel) == len(names) else {})

    def stream(self) -> JointStateStream:
        J, N = len(self.names), len(self.stamps)
        pos = np.full((N, J), np.nan)
        vel = np.full((N, J), np.nan)
        for i in range(N):
            for j, n in enumerate(self.names):
                pos[i, j] = self.pos[i].get(n, np.nan)
                vel[i, j] = self.vel[i].get(n, np.nan)
        return JointStateStream(
            stamps=np.asarray(self.stamps, float),
            names=list(self.names),
            positions=pos,
            velocities=vel,
            topic=self.topic,
        )


class ImuAccumulator:
    """``sensor_msgs/Imu`` → :class:`ImuStream` (NaN orientation where covariance[0] == -1)."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.rows: list[tuple] = []
        self.frame = "imu_link"

    def add(self, msg, log_time_ns: int) -> None:
        if not self.rows:
            self.frame = msg.header.frame_id.lstrip("/")
        q, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        quat = (q.x, q.y, q.z, q.w) if msg.orientation_covariance[0] != -1 else (np.nan,) * 4
        self.rows.append((stamp_of(msg.header, log_time_ns), *quat, w.x, w.y, w.z, a.x, a.y, a.z))

    def stream(self) -> ImuStream:
        a = np.asarray(self.rows, dtype=np.float64).reshape(-1, 11)
        return ImuStream(
            stamps=a[:, 0].copy(),
            orientations=a[:, 1:5].copy(),
            angular_velocity=a[:, 5:8].copy(),
            linear_acceleration=a[:, 8:11].copy(),
            frame_id=self.frame,
            topic=self.topic,
        )


class PoseAccumulator:
    """``geometry_msgs/PoseStamped`` → :class:`~lego_slam.core.trajectory.Trajectory`."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.rows: list[tuple] = []
        self.frame = "map"

    def add(self, msg, log_time_ns: int) -> None:
        if not self.rows:
            self.frame = msg.header.frame_id.lstrip("/")
        p, q = msg.pose.position, msg.pose.orientation
        self.rows.append((stamp_of(msg.header, log_time_ns), p.x, p.y, p.z, q.x, q.y, q.z, q.w))

    def trajectory(self, name: str = "ground truth") -> Trajectory:
        a = np.asarray(self.rows, dtype=np.float64).reshape(-1, 8)
        a = a[np.argsort(a[:, 0], kind="stable")]
        return Trajectory(
            a[:, 0], a[:, 1:4], a[:, 4:8], frame_id=self.frame, child_frame_id="base_link", name=name
        )


class TFAccumulator:
    """``tf2_msgs/TFMessage`` of ``/tf`` and ``/tf_static`` → edges for :class:`TFBuffer`."""

    def __init__(self) -> None:
        self.static: dict[tuple[str, str], np.ndarray] = {}
        self.dynamic: dict[tuple[str, str], list[tuple]] = {}

    def add(self, msg, log_time_ns: int, *, static: bool) -> None:
        for tr in msg.transforms:
            key = (tr.header.frame_id.lstrip("/"), tr.child_frame_id.lstrip("/"))
            t, r = tr.transform.translation, tr.transform.rotation
            row = (stamp_of(tr.header, log_time_ns), t.x, t.y, t.z, r.x, r.y, r.z, r.w)
            if static:
                self.static[key] = np.asarray(row[1:])
            else:
                self.dynamic.setdefault(key, []).append(row)

    def fill(self, tf, warnings: list[str]) -> None:
        for (parent, child), v in self.static.items():
            try:
                tf.add_static(parent, child, geo.transform_from_pos_quat(v[:3], v[3:]))
            except RecordingError as exc:
                warnings.append(f"/tf_static: {exc}")
        for (parent, child), rows in self.dynamic.items():
            a = np.asarray(rows, dtype=np.float64)
            try:
                tf.add_dynamic(parent, child, a[:, 0], geo.transform_from_pos_quat(a[:, 1:4], a[:, 4:8]))
            except RecordingError as exc:
                warnings.append(f"/tf: {exc}")


def camera_info_from_msg(msg, topic: str) -> CameraInfo:
    """``sensor_msgs/CameraInfo`` (ROS 2 ``k``/``d`` or ROS 1 ``K``/``D`` fields) → :class:`CameraInfo`."""

    def f(*names):
        for n in names:
            if hasattr(msg, n):
                return np.asarray(getattr(msg, n), dtype=np.float64)
        return np.zeros(0)

    K, D, R, P = f("k", "K"), f("d", "D"), f("r", "R"), f("p", "P")
    return CameraInfo(
        width=int(msg.width),
        height=int(msg.height),
        K=K.reshape(3, 3),
        D=D.reshape(-1),
        distortion_model=msg.distortion_model,
        R=R.reshape(3, 3) if R.size == 9 else np.eye(3),
        P=P.reshape(3, 4) if P.size == 12 else None,
        frame_id=msg.header.frame_id.lstrip("/"),
        topic=topic,
        stamp=msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
    )
