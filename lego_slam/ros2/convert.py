"""numpy ↔ rclpy messages (ROS 2 Jazzy ``sensor_msgs``, ``nav_msgs``, ``geometry_msgs``, ``visualization_msgs``).

Incoming messages are turned into the same numbers the offline reader
produces from a bag (same field handling, same float conversions; images and
``CameraInfo`` go through :func:`lego_slam.io.decode.decode_image` and
:func:`lego_slam.io.convert.camera_info_from_msg`), so a node and the offline
CLI compute on identical inputs.  Message classes are imported inside the
functions: the module imports without ROS.

Examples
--------
>>> sec_to_time_fields(1750075200.25)
(1750075200, 250000000)
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np

from ..core import geometry as geo
from ..io.convert import camera_info_from_msg
from ..io.decode import decode_image

__all__ = [
    "LaserScanData",
    "sec_to_time_fields",
    "stamp_to_sec",
    "to_stamp",
    "scan_from_msg",
    "odom_pose_from_msg",
    "odometry_msg",
    "pose_msg",
    "pose_stamped_msg",
    "occupancy_grid_msg",
    "occupancy_from_msg",
    "transform_stamped_msg",
    "transform_from_msg",
    "marker_array_msg",
    "image_from_msg",
    "camera_info_from_ros",
    "from_rosbags",
]


@dataclass
class LaserScanData:
    """One ``sensor_msgs/LaserScan`` as numpy.

    Attributes
    ----------
    stamp : float, seconds (header stamp, time of the first beam)
    ranges : (B,) float32, metres as recorded
    angles : (B,) float64, radians, laser frame (``angle_min + i · angle_increment``, as the reader)
    range_min, range_max : float, metres
    frame_id : str
    time_increment : float, seconds between beams
    """

    stamp: float
    ranges: np.ndarray
    angles: np.ndarray
    range_min: float
    range_max: float
    frame_id: str
    time_increment: float


def stamp_to_sec(stamp) -> float:
    """``builtin_interfaces/Time`` → float seconds (as the bag reader computes it)."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_time_fields(t: float) -> tuple[int, int]:
    """Float seconds → ``(sec, nanosec)`` with ``0 <= nanosec < 1e9``."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), nsec


def to_stamp(t):
    """Float seconds (or a ``Time`` message, returned as is) → ``builtin_interfaces/Time``."""
    from builtin_interfaces.msg import Time  # optional ROS 2 extra

    if isinstance(t, Time):
        return t
    sec, nsec = sec_to_time_fields(float(t))
    return Time(sec=sec, nanosec=nsec)


def scan_from_msg(msg) -> LaserScanData:
    """``sensor_msgs/LaserScan`` → :class:`LaserScanData`."""
    ranges = np.asarray(msg.ranges, dtype=np.float32)
    n = ranges.size
    return LaserScanData(
        stamp=stamp_to_sec(msg.header.stamp),
        ranges=ranges,
        angles=float(msg.angle_min) + np.arange(n) * float(msg.angle_increment),
        range_min=float(msg.range_min),
        range_max=float(msg.range_max),
        frame_id=msg.header.frame_id.lstrip("/"),
        time_increment=float(msg.time_increment),
    )


def odom_pose_from_msg(msg) -> tuple[float, np.ndarray]:
    """``nav_msgs/Odometry`` → ``(stamp seconds, [x, y, yaw])`` of the child frame in the header frame."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = geo.yaw_from_quat(np.array([[q.x, q.y, q.z, q.w]]))[0]
    return stamp_to_sec(msg.header.stamp), np.array([p.x, p.y, yaw])


def pose_msg(pose_or_T):
    """``geometry_msgs/Pose`` from a planar pose ``[x, y, yaw]`` or a 4×4 transform."""
    from geometry_msgs.msg import Pose  # optional ROS 2 extra

    a = np.asarray(pose_or_T, dtype=float)
    if a.shape == (3,):  # as Trajectory.from_se2 (a TUM file of the pose has the same quaternion)
        pos, quat = np.array([a[0], a[1], 0.0]), geo.quat_from_yaw(a[2])
    else:
        pos, quat = geo.pos_quat_from_transform(a)
    m = Pose()
    m.position.x, m.position.y, m.position.z = (float(v) for v in pos)
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (float(v) for v in quat)
    return m


def odometry_msg(stamp, pose, frame_id: str, child_frame_id: str, velocity=None):
    """``nav_msgs/Odometry`` of ``pose = [x, y, yaw]`` (and ``velocity = [vx, vy, wz]``, child frame)."""
    from nav_msgs.msg import Odometry  # optional ROS 2 extra

    m = Odometry()
    m.header.stamp = to_stamp(stamp)
    m.header.frame_id = frame_id
    m.child_frame_id = child_frame_id
    m.pose.pose = pose_msg(pose)
    if velocity is not None:
        v = np.asarray(velocity, dtype=float)
        m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z = (float(x) for x in v)
    return m


def pose_stamped_msg(stamp, pose_or_T, frame_id: str):
    """``geometry_msgs/PoseStamped`` from ``[x, y, yaw]`` or a 4×4 transform."""
    from geometry_msgs.msg import PoseStamped  # optional ROS 2 extra

    m = PoseStamped()
    m.header.stamp = to_stamp(stamp)
    m.header.frame_id = frame_id
    m.pose = pose_msg(pose_or_T)
    return m


def occupancy_grid_msg(stamp, occupancy: np.ndarray, spec):
    """``nav_msgs/OccupancyGrid`` from ``(H, W)`` int8 −1/0/100 (row 0 at the origin) and a ``GridSpec``."""
    from nav_msgs.msg import OccupancyGrid  # optional ROS 2 extra

    occ = np.asarray(occupancy, dtype=np.int8)
    if occ.shape != (spec.height, spec.width):
        raise ValueError(f"occupancy {occ.shape} does not match the grid {spec.height} x {spec.width}")
    m = OccupancyGrid()
    m.header.stamp = to_stamp(stamp)
    m.header.frame_id = spec.frame_id
    m.info.map_load_time = m.header.stamp
    m.info.resolution = float(spec.resolution)
    m.info.width, m.info.height = int(spec.width), int(spec.height)
    m.info.origin = pose_msg(np.array(spec.origin, dtype=float))
    m.data = occ.reshape(-1).tobytes()
    return m


def occupancy_from_msg(msg) -> tuple[np.ndarray, float, np.ndarray]:
    """``nav_msgs/OccupancyGrid`` → ``((H, W) int8, resolution m, origin [x, y, yaw])``."""
    occ = np.asarray(msg.data, dtype=np.int8).reshape(msg.info.height, msg.info.width)
    o = msg.info.origin
    yaw = geo.yaw_from_quat(np.array([[o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w]]))
    return occ, float(msg.info.resolution), np.array([o.position.x, o.position.y, yaw[0]])


def transform_stamped_msg(stamp, parent: str, child: str, T: np.ndarray):
    """``geometry_msgs/TransformStamped`` carrying ``T_parent_child`` (4×4)."""
    from geometry_msgs.msg import TransformStamped  # optional ROS 2 extra

    pos, quat = geo.pos_quat_from_transform(np.asarray(T, dtype=float))
    m = TransformStamped()
    m.header.stamp = to_stamp(stamp)
    m.header.frame_id = parent
    m.child_frame_id = child
    t, r = m.transform.translation, m.transform.rotation
    t.x, t.y, t.z = (float(v) for v in pos)
    r.x, r.y, r.z, r.w = (float(v) for v in quat)
    return m


def transform_from_msg(msg) -> tuple[float, str, str, np.ndarray]:
    """``geometry_msgs/TransformStamped`` (rclpy or rosbags) → ``(stamp, parent, child, T (4, 4))``.

    Uses :func:`lego_slam.core.geometry.transform_from_pos_quat` like the bag reader's TF buffer.
    """
    t, r = msg.transform.translation, msg.transform.rotation
    T = geo.transform_from_pos_quat(np.array([t.x, t.y, t.z]), np.array([r.x, r.y, r.z, r.w]))
    return stamp_to_sec(msg.header.stamp), msg.header.frame_id.lstrip("/"), msg.child_frame_id.lstrip("/"), T


def marker_array_msg(stamp, marker_map, frame_id: str, *, ns: str = "aruco", thickness: float = 0.01):
    """``visualization_msgs/MarkerArray``: one flat cube (and an id label) per marker of a ``MarkerMap``.

    The cube is ``size × size × thickness`` metres at ``T_map_m`` (z out of
    the wall); it starts with a DELETEALL so markers that left the map vanish.
    """
    from visualization_msgs.msg import Marker, MarkerArray  # optional ROS 2 extra

    arr = MarkerArray()
    clear = Marker()
    clear.header.frame_id = frame_id
    clear.ns = ns
    clear.action = Marker.DELETEALL
    arr.markers.append(clear)
    size = float(getattr(marker_map, "size", 0.1) or 0.1)
    for mid, T in sorted(marker_map.as_dict().items()):
        for kind in ("cube", "label"):
            m = Marker()
            m.header.stamp = to_stamp(stamp)
            m.header.frame_id = frame_id
            m.ns = ns if kind == "cube" else ns + "_ids"
            m.id = int(mid)
            m.action = Marker.ADD
            m.pose = pose_msg(T)
            m.frame_locked = False
            if kind == "cube":
                m.type = Marker.CUBE
                m.scale.x, m.scale.y, m.scale.z = size, size, thickness
                m.color.r, m.color.g, m.color.b, m.color.a = 0.1, 0.4, 0.9, 0.9
            else:
                m.type = Marker.TEXT_VIEW_FACING
                m.text = str(int(mid))
                m.scale.z = 0.5 * size
                m.pose.position.z += 0.05
                m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 1.0, 1.0, 1.0
            arr.markers.append(m)
    return arr


def image_from_msg(msg) -> np.ndarray:
    """``sensor_msgs/CompressedImage`` or ``Image`` → ``(H, W, 3)`` uint8 BGR (the reader's decoder)."""
    return decode_image(msg)


def camera_info_from_ros(msg, topic: str = "/camera/camera/color/camera_info"):
    """``sensor_msgs/CameraInfo`` → :class:`lego_slam.io.types.CameraInfo` (the reader's conversion)."""
    return camera_info_from_msg(msg, topic)


def _element_class(slot):
    """The rclpy class of a nested-message slot (or of its sequence elements); None for basic types."""
    t = getattr(slot, "value_type", slot)
    if not hasattr(t, "namespaces"):
        return None
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def from_rosbags(obj, cls):
    """A rosbags message object (ROS 1 or ROS 2) → an rclpy message of class ``cls``, field by field.

    Fields the rclpy type does not have (ROS 1's ``Header.seq``) are dropped;
    ROS 1 times already come as ``sec``/``nanosec`` from rosbags.  Used by the
    bag player for ROS 1 bags whose definitions rosbags cannot turn into CDR
    directly (old ``roslib/Header``).
    """
    msg = cls()
    for (name, _), slot in zip(cls.get_fields_and_field_types().items(), cls.SLOT_TYPES):
        if not hasattr(obj, name):
            continue
        value = getattr(obj, name)
        sub = _element_class(slot)
        if sub is None:
            if isinstance(value, np.ndarray) and value.dtype == np.uint8:
                value = value.tobytes()  # uint8[] (image data): rclpy takes bytes
            setattr(msg, name, value)
        elif hasattr(slot, "value_type"):
            setattr(msg, name, [from_rosbags(v, sub) for v in value])
        else:
            setattr(msg, name, from_rosbags(value, sub))
    return msg
