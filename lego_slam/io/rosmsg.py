"""Build ROS 2 (Jazzy) message objects from numpy values, for :class:`~lego_slam.io.writer.BagWriter`.

:class:`MessageFactory` wraps a rosbags typestore; each method takes plain
floats and arrays (seconds, metres, radians, 4×4 transforms) and returns a
message object ready for ``typestore.serialize_cdr``.  Nothing here touches
a file.

Examples
--------
>>> f = MessageFactory()
>>> m = f.pose_stamped(12.5, [[1, 0, 0, 2.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], frame_id="map")
>>> (m.header.stamp.sec, m.header.stamp.nanosec, m.pose.position.x)
(12, 500000000, 2.0)
"""

from __future__ import annotations

import numpy as np

from ..core import geometry as geo
from ..core.errors import RecordingError
from .types import CameraInfo

INF_TIME = (2147483647, 4294967295)  # how ROS 2 writes an infinite QoS duration
MARKER_TYPES = {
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


def stamp_to_ns(stamp: float) -> int:
    """Float seconds → integer nanoseconds (rounded to the nearest ns)."""
    return int(round(float(stamp) * 1e9))


def jazzy_typestore():
    """rosbags' ROS 2 Jazzy typestore."""
    from rosbags.typesys import Stores, get_typestore  # rosbags: slow to import

    return get_typestore(Stores.ROS2_JAZZY)


def recorded_qos(*, transient_local: bool):
    """The QoS a recorder stores: reliable, keep-last; transient-local (latched) for ``/tf_static``."""
    # rosbags: slow to import
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    inf = QosTime(*INF_TIME)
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


def _cov(c, n: int) -> np.ndarray:
    if c is None:
        return np.zeros(n * n, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64).reshape(-1)
    if c.size != n * n:
        raise RecordingError(f"covariance must have {n * n} values, got {c.size}")
    return c.copy()


class MessageFactory:
    """Message objects of one typestore (default: Jazzy), built from numpy values."""

    def __init__(self, typestore=None) -> None:
        self.ts = typestore if typestore is not None else jazzy_typestore()
        self.T = self.ts.types

    # ----------------------------------------------------------------- pieces
    def time(self, stamp: float):
        ns = stamp_to_ns(stamp)
        return self.T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def duration(self, seconds: float):
        ns = stamp_to_ns(seconds)
        return self.T["builtin_interfaces/msg/Duration"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, stamp: float, frame_id: str):
        return self.T["std_msgs/msg/Header"](stamp=self.time(stamp), frame_id=frame_id)

    def vec3(self, v):
        v = np.asarray(v, dtype=float).reshape(3)
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q):
        q = np.asarray(q, dtype=float).reshape(4)
        return self.T["geometry_msgs/msg/Quaternion"](
            x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
        )

    def pose(self, T):
        p, q = geo.pos_quat_from_transform(np.asarray(T, dtype=float).reshape(4, 4))
        point = self.T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))
        return self.T["geometry_msgs/msg/Pose"](position=point, orientation=self.quat(q))

    # --------------------------------------------------------------- messages
    def laser_scan(self, stamp, ranges, *, angle_min, angle_increment, range_min, range_max, frame_id,
                   time_increment=0.0, scan_time=0.0, intensities=None):  # fmt: skip
        r = np.asarray(ranges, dtype=np.float32).reshape(-1)
        inten = (
            np.zeros(0, np.float32)
            if intensities is None
            else np.asarray(intensities, np.float32).reshape(-1)
        )
        return self.T["sensor_msgs/msg/LaserScan"](
            header=self.header(stamp, frame_id),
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

    def odometry(self, stamp, pose_xyyaw, velocity_vxvywz, *, frame_id, child_frame_id,
                 pose_covariance=None, twist_covariance=None):  # fmt: skip
        T = self.T
        v = np.asarray(velocity_vxvywz, dtype=float).reshape(3)
        twist = T["geometry_msgs/msg/Twist"](
            linear=self.vec3([v[0], v[1], 0.0]), angular=self.vec3([0.0, 0.0, v[2]])
        )
        pose = self.pose(geo.transform_from_se2(np.asarray(pose_xyyaw, dtype=float).reshape(3)))
        return T["nav_msgs/msg/Odometry"](
            header=self.header(stamp, frame_id),
            child_frame_id=child_frame_id,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=_cov(pose_covariance, 6)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist, covariance=_cov(twist_covariance, 6)
            ),
        )

    def joint_state(self, stamp, names, positions, velocities=None, efforts=None):
        def arr(x):
            return np.zeros(0) if x is None else np.asarray(x, dtype=np.float64).reshape(-1).copy()

        names = [str(n) for n in names]
        pos = arr(positions)
        if len(pos) != len(names):
            raise RecordingError(f"{len(names)} joint names but {len(pos)} positions")
        return self.T["sensor_msgs/msg/JointState"](
            header=self.header(stamp, ""),
            name=names,
            position=pos,
            velocity=arr(velocities),
            effort=arr(efforts),
        )

    def imu(self, stamp, *, orientation, angular_velocity, linear_acceleration, frame_id,
            orientation_covariance=None, angular_velocity_covariance=None,
            linear_acceleration_covariance=None):  # fmt: skip
        oc = _cov(orientation_covariance, 3)
        if orientation is None:  # REP 145: covariance[0] = -1 says "no orientation estimate"
            orientation = [0.0, 0.0, 0.0, 1.0]
            oc = np.zeros(9)
            oc[0] = -1.0
        return self.T["sensor_msgs/msg/Imu"](
            header=self.header(stamp, frame_id),
            orientation=self.quat(orientation),
            orientation_covariance=oc,
            angular_velocity=self.vec3(angular_velocity),
            angular_velocity_covariance=_cov(angular_velocity_covariance, 3),
            linear_acceleration=self.vec3(linear_acceleration),
            linear_acceleration_covariance=_cov(linear_acceleration_covariance, 3),
        )

    def tf_message(self, stamp, transforms):
        T = self.T
        items = []
        for parent, child, M in transforms:
            p, q = geo.pos_quat_from_transform(np.asarray(M, dtype=float).reshape(4, 4))
            items.append(
                T["geometry_msgs/msg/TransformStamped"](
                    header=self.header(stamp, parent),
                    child_frame_id=child,
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=self.vec3(p), rotation=self.quat(q)
                    ),
                )
            )
        return T["tf2_msgs/msg/TFMessage"](transforms=items)

    def compressed_image(self, stamp, data: bytes, *, format: str, frame_id: str):
        return self.T["sensor_msgs/msg/CompressedImage"](
            header=self.header(stamp, frame_id),
            format=format,
            data=np.frombuffer(bytes(data), dtype=np.uint8).copy(),
        )

    def image(self, stamp, array, *, encoding: str, frame_id: str):
        a = np.ascontiguousarray(array)
        if a.ndim not in (2, 3):
            raise RecordingError(f"an image must be (H, W) or (H, W, C), got {a.shape}")
        return self.T["sensor_msgs/msg/Image"](
            header=self.header(stamp, frame_id),
            height=int(a.shape[0]),
            width=int(a.shape[1]),
            encoding=encoding,
            is_bigendian=0,
            step=int(a.strides[0]),
            data=a.view(np.uint8).reshape(-1).copy(),
        )

    def camera_info(self, stamp, info: CameraInfo):
        T = self.T
        K = np.asarray(info.K, dtype=float).reshape(3, 3)
        P = (
            np.hstack([K, np.zeros((3, 1))])
            if info.P is None
            else np.asarray(info.P, dtype=float).reshape(3, 4)
        )
        return T["sensor_msgs/msg/CameraInfo"](
            header=self.header(stamp, info.frame_id),
            height=int(info.height),
            width=int(info.width),
            distortion_model=info.distortion_model,
            d=np.asarray(info.D, dtype=np.float64).reshape(-1).copy(),
            k=K.reshape(-1).copy(),
            r=np.asarray(info.R, dtype=float).reshape(-1).copy(),
            p=P.reshape(-1).copy(),
            binning_x=0,
            binning_y=0,
            roi=T["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )

    def pose_stamped(self, stamp, T_4x4, *, frame_id: str):
        return self.T["geometry_msgs/msg/PoseStamped"](
            header=self.header(stamp, frame_id), pose=self.pose(T_4x4)
        )

    def occupancy_grid(self, stamp, data_int8_HxW, *, resolution, origin_xyyaw, frame_id):
        g = np.asarray(data_int8_HxW)
        if g.ndim != 2:
            raise RecordingError(f"an occupancy grid must be 2-D, got {g.shape}")
        T = self.T
        info = T["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(stamp),
            resolution=float(resolution),
            width=int(g.shape[1]),
            height=int(g.shape[0]),
            origin=self.pose(geo.transform_from_se2(np.asarray(origin_xyyaw, dtype=float).reshape(3))),
        )
        return T["nav_msgs/msg/OccupancyGrid"](
            header=self.header(stamp, frame_id), info=info, data=g.astype(np.int8).reshape(-1).copy()
        )

    def path(self, stamp, traj, *, frame_id: str):
        M = traj.matrices
        poses = [self.pose_stamped(float(s), M[i], frame_id=frame_id) for i, s in enumerate(traj.stamps)]
        return self.T["nav_msgs/msg/Path"](header=self.header(stamp, frame_id), poses=poses)

    def marker(self, stamp, m: dict, index: int = 0):
        """One ``visualization_msgs/Marker`` from a dict (keys: see :meth:`BagWriter.marker_array`)."""
        T = self.T
        mtype = m.get("type", "sphere")
        if isinstance(mtype, str):
            if mtype not in MARKER_TYPES:
                raise RecordingError(f"unknown marker type {mtype!r}; known: {', '.join(MARKER_TYPES)}")
            mtype = MARKER_TYPES[mtype]
        c = [float(x) for x in m.get("color", (1.0, 0.0, 0.0, 1.0))]
        pts = np.asarray(m.get("points", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        return T["visualization_msgs/msg/Marker"](
            header=self.header(stamp, m.get("frame_id", "map")),
            ns=str(m.get("ns", "")),
            id=int(m.get("id", index)),
            type=int(mtype),
            action=int(m.get("action", 0)),
            pose=self.pose(m.get("pose", np.eye(4))),
            scale=self.vec3(m.get("scale", (0.1, 0.1, 0.1))),
            color=T["std_msgs/msg/ColorRGBA"](r=c[0], g=c[1], b=c[2], a=c[3]),
            lifetime=self.duration(m.get("lifetime", 0.0)),
            frame_locked=False,
            points=[T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]) for p in pts.tolist()],
            colors=[],
            texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=self.header(0.0, ""), format="", data=np.zeros(0, np.uint8)
            ),
            uv_coordinates=[],
            text=str(m.get("text", "")),
            mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False,
        )

    def marker_array(self, stamp, markers):
        return self.T["visualization_msgs/msg/MarkerArray"](
            markers=[self.marker(stamp, m, i) for i, m in enumerate(markers)]
        )
