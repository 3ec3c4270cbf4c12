"""``grid_mapper``: scans + a pose source → ``nav_msgs/OccupancyGrid`` on ``/map`` (latched).

Subscribes ``/scan`` (sensor-data QoS) and a pose source — ``/odom_icp``
(``nav_msgs/Odometry``, the default), wheel ``/odom``, or a
``geometry_msgs/PoseStamped`` topic such as ``/ground_truth``
(``pose_type: pose``) — and integrates every scan with
:class:`~lego_slam.ros2.live_grid.LiveGridMapper`, i.e. the offline
``lego-slam map`` one scan at a time: the report's 20 × 20 m grid at 5 cm,
−1/0/100, published at ``publish_rate`` Hz with transient-local QoS, like
``map_server`` (RViz2 and Foxglove get the map whenever they connect).

A scan waits until the pose source has a pose at or after its last beam (the
pose is interpolated like the offline mapper); when no pose came for
``pose_wait`` seconds it is integrated with what there is or skipped as
``"no pose"``.  A pose source that never appears is logged every
``warn_period`` seconds; the node keeps running (with ``frame_id`` set it
publishes the all-unknown grid meanwhile; otherwise the first pose names the
grid's frame).
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from .convert import occupancy_grid_msg, scan_from_msg, stamp_to_sec
from .params import declared
from .qos import qos_profile
from .runtime import Node, require_rclpy

__all__ = ["GridMapperNode", "GRID_DEFAULTS"]

GRID_DEFAULTS = {
    "scan_topic": "/scan",
    "pose_topic": "/odom_icp",
    "pose_type": "odometry",  # "odometry" (nav_msgs/Odometry) or "pose" (geometry_msgs/PoseStamped)
    "map_topic": "/map",
    "frame_id": "",  # grid frame; "" = the pose source's frame
    "base_frame": "base_link",
    "size": [20.0, 20.0],
    "resolution": 0.05,
    "centre": [0.0, 0.0],
    "model": "urg",  # "urg" (SensorModel()) or "sick" (SensorModel.sick_lms())
    "max_range": -1.0,  # < 0: the model's default
    "clear_range": -1.0,  # < 0: the model's default
    "deskew": True,
    "publish_rate": 1.0,
    "scan_qos": "sensor_data",
    "qos_depth": 10,
    "pose_wait": 0.5,
    "mount_wait": 2.0,
    "laser_mount": [0.0],
    "warn_period": 5.0,
}


class GridMapperNode(Node):
    """Occupancy-grid node (see the module docstring); ROS parameters = :data:`GRID_DEFAULTS`."""

    def __init__(self, name: str = "grid_mapper", **kwargs) -> None:
        require_rclpy("the grid_mapper node")
        from dataclasses import replace

        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import OccupancyGrid, Odometry
        from sensor_msgs.msg import LaserScan

        from ..grid import SensorModel
        from .live_grid import PoseHistory
        from .tf import StaticTransforms

        super().__init__(name, **kwargs)
        p = self.p = declared(self, GRID_DEFAULTS)
        if p["pose_type"] not in ("odometry", "pose"):
            raise ValueError(f"grid_mapper: pose_type must be 'odometry' or 'pose', got {p['pose_type']!r}")
        model = SensorModel.sick_lms() if p["model"] == "sick" else SensorModel()
        over = {k: float(p[k]) for k in ("max_range", "clear_range") if p[k] >= 0}
        self.model = replace(model, **over) if over else model
        self.poses = PoseHistory()
        self.mapper = None  # created with the first pose (its frame names the grid's)
        self.pending: deque = deque(maxlen=2000)  # scans waiting for poses (the oldest go first)
        self.static_tf = StaticTransforms(self)
        self.mount = None
        depth = int(p["qos_depth"])
        self.create_subscription(LaserScan, p["scan_topic"], self._on_scan, qos_profile(p["scan_qos"], depth))
        pose_cls = Odometry if p["pose_type"] == "odometry" else PoseStamped
        self.create_subscription(
            pose_cls, p["pose_topic"], self._on_pose, qos_profile("reliable", max(depth, 100))
        )
        self.pub = self.create_publisher(OccupancyGrid, p["map_topic"], qos_profile("latched"))
        self.n_published = 0
        self._published_stamp = None
        self._last_pose_wall: float | None = None
        self._last_warn = time.monotonic()
        period = 1.0 / p["publish_rate"] if p["publish_rate"] > 0 else 1.0
        self.create_timer(period, self._publish)
        self.create_timer(0.05, self._on_timer)
        if p["frame_id"]:
            self._make_mapper(p["frame_id"])

    def _make_mapper(self, frame: str):
        from ..grid import GridSpec
        from .live_grid import LiveGridMapper

        p = self.p
        spec = GridSpec.centred(
            tuple(p["size"]), p["resolution"], tuple(p["centre"]), frame_id=p["frame_id"] or frame
        )
        self.poses.frame_id = spec.frame_id
        self.mapper = LiveGridMapper(spec, self.model)

    # ------------------------------------------------------------ callbacks
    def _on_pose(self, msg) -> None:
        self._last_pose_wall = time.monotonic()
        pose = msg.pose.pose if self.p["pose_type"] == "odometry" else msg.pose
        if self.mapper is None:
            self._make_mapper(msg.header.frame_id.lstrip("/") or "map")
        q, t = pose.orientation, pose.position
        self.poses.add_pos_quat(stamp_to_sec(msg.header.stamp), [t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
        self._process()

    def _on_scan(self, msg) -> None:
        self.pending.append((scan_from_msg(msg), time.monotonic()))
        self._process()

    def _on_timer(self) -> None:
        self._process()
        now = time.monotonic()
        if now - self._last_warn > self.p["warn_period"]:
            self._last_warn = now
            if len(self.poses) == 0:
                self.get_logger().warning(f"no pose received on {self.p['pose_topic']} yet; waiting")
            elif not self.pending and (self.mapper is None or self.mapper.n_integrated == 0):
                self.get_logger().warning(f"no scan received on {self.p['scan_topic']} yet; waiting")

    # ------------------------------------------------------------ the work
    def _laser_mount(self, frame: str, waited: float):
        lm = list(self.p["laser_mount"])
        if len(lm) == 3:
            from ..geometry import transform_from_se2

            return transform_from_se2(np.asarray(lm, dtype=float))
        T = self.static_tf.lookup(self.p["base_frame"], frame)
        if T is not None or waited < self.p["mount_wait"]:
            return T
        self.get_logger().warning(
            f"no static transform {self.p['base_frame']} -> {frame}: laser at the base origin"
        )
        return np.eye(4)

    def _process(self) -> None:
        while self.pending and self.mapper is not None:
            scan, received = self.pending[0]
            if self.mount is None:
                self.mount = self._laser_mount(scan.frame_id, time.monotonic() - received)
                if self.mount is None:
                    return
            sweep = scan.time_increment * max(len(scan.ranges) - 1, 0) if self.p["deskew"] else 0.0
            quiet = time.monotonic() - max(received, self._last_pose_wall or received)
            if not self.poses.covers(scan.stamp + sweep) and quiet < self.p["pose_wait"]:
                return
            self.pending.popleft()
            start, end = self.poses.laser_poses(scan.stamp, sweep, self.mount)
            self.mapper.integrate(
                scan.stamp, scan.ranges, scan.angles, scan.range_min, scan.range_max, start, end
            )

    def _publish(self) -> None:
        if self.mapper is None:
            return
        stamp = self.mapper.last_stamp
        if stamp is not None and stamp == self._published_stamp:
            return  # nothing new (the latched last map stays available)
        self._published_stamp = stamp
        t = stamp if stamp is not None else self.get_clock().now().nanoseconds * 1e-9
        self.pub.publish(occupancy_grid_msg(t, self.mapper.occupancy(), self.mapper.grid.spec))
        self.n_published += 1
