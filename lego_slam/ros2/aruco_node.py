"""``aruco_slam``: the report's slam_node — ArUco marker map and camera/robot pose from the colour camera.

Subscribes the colour images (``sensor_msgs/CompressedImage`` on
``/camera/camera/color/image_raw/compressed``, or raw ``sensor_msgs/Image``
with ``image_type: raw``; sensor-data QoS) and their ``camera_info``.  Every
image's markers are detected and posed as offline
(:class:`~lego_slam.ros2.live_markers.ObservationLog`); every
``map_period`` seconds, when new frames came, the marker map is rebuilt with
:func:`lego_slam.marker_slam.build_marker_map` over all observations so far (in a
thread of its own, so images keep being detected meanwhile) and published as
a ``visualization_msgs/MarkerArray`` on ``/aruco/markers``.  Each image is
then localised against the current map: ``geometry_msgs/PoseStamped`` of the
optical frame on ``/aruco/camera_pose`` and of the robot's base (through
the static camera mount) on ``/aruco/pose``, in the marker map's own frame
(``MarkerMap.frame_id``: ``marker_map``, z up on the first marker seen —
:data:`lego_slam.marker_slam.MARKER_MAP_FRAME`, the frame ``lego-slam markers``
writes; ``map_frame`` renames it).

The base frame is found in the TF tree as the offline commands find it
(:func:`lego_slam.io.frames.base_frame`: the frame ``odom`` moves, else
``base_link`` / ``base_footprint``, else the single root), or named with
``base_frame``; the camera mount is the composed static chain from it to
the images' optical frame (:func:`~lego_slam.io.frames.sensor_mount`).
Images wait for ``camera_info`` and, up to ``mount_wait`` seconds, for that
chain; when there is none by then the node says why (no TF, an unknown or
ambiguous base, a missing link) and publishes ``/aruco/camera_pose`` only —
never a base pose through a guessed mount.  Fewer than two markers seen so
far is logged, not fatal.  The node publishes no transform (see
:mod:`lego_slam.ros2.tf`).
"""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np

from ..core.errors import MarkerError, RecordingError
from ..io.frames import sensor_mount
from .convert import camera_info_from_ros, image_from_msg, marker_array_msg, pose_stamped_msg, stamp_to_sec
from .params import declared
from .qos import qos_profile
from .runtime import Node, require_rclpy
from .tf import StaticTransforms

__all__ = ["ArucoSlamNode", "ARUCO_DEFAULTS"]

ARUCO_DEFAULTS = {
    "image_topic": "/camera/camera/color/image_raw/compressed",
    "image_type": "compressed",  # or "raw" (sensor_msgs/Image)
    "camera_info_topic": "/camera/camera/color/camera_info",
    "dictionary": "DICT_4X4_100",
    "size": 0.12,
    "step": 1,  # use every n-th image
    "constrain": False,  # markers at one height, upright, on vertical walls (lego-slam markers --constrain)
    "drop_inconsistent": False,
    "keyframe_step": 0,  # 0: the mapper's default
    "map_period": 5.0,
    "map_frame": "",  # "": the marker map's own frame (MarkerMap.frame_id "marker_map", as lego-slam markers)
    "base_frame": "",  # "": from the TF tree, as the offline commands (lego_slam.io.frames.base_frame)
    "markers_topic": "/aruco/markers",
    "pose_topic": "/aruco/pose",
    "camera_pose_topic": "/aruco/camera_pose",
    "image_qos": "sensor_data",
    "qos_depth": 10,
    "mount_wait": 2.0,
    "warn_period": 5.0,
}


class ArucoSlamNode(Node):
    """Marker SLAM node (see the module docstring); ROS parameters = :data:`ARUCO_DEFAULTS`."""

    def __init__(self, name: str = "aruco_slam", **kwargs) -> None:
        require_rclpy("the aruco_slam node")
        from geometry_msgs.msg import PoseStamped  # optional ROS 2 extra
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image  # optional ROS 2 extra
        from visualization_msgs.msg import MarkerArray  # optional ROS 2 extra

        from ..marker_slam import BundleConfig  # cv2 + scipy: slow to import

        super().__init__(name, **kwargs)
        p = self.p = declared(self, ARUCO_DEFAULTS)
        if p["image_type"] not in ("compressed", "raw"):
            raise ValueError(f"aruco_slam: image_type must be 'compressed' or 'raw', got {p['image_type']!r}")
        if not p["size"] > 0:
            raise MarkerError(f"aruco_slam: marker size must be positive, got {p['size']}")
        self.options = BundleConfig(common_height=p["constrain"], vertical=p["constrain"])
        self.info = None
        self.log = None  # ObservationLog, once camera_info (and the mount) are known
        self.pending: deque = deque(maxlen=300)
        self.static_tf = StaticTransforms(self, dynamic=True)  # /tf too: the frame odom moves is the base
        self.base = None  # the robot's base frame once the camera mount is known (None: camera poses only)
        self.marker_map = None
        self.mapped_frames = 0  # frames the current map was built from
        self.map_seconds: list[float] = []
        self.n_maps = 0  # marker maps published
        self.n_images = 0
        self._lock = threading.Lock()
        depth = int(p["qos_depth"])
        img_cls = CompressedImage if p["image_type"] == "compressed" else Image
        self.create_subscription(
            img_cls, p["image_topic"], self._on_image, qos_profile(p["image_qos"], depth)
        )
        self.create_subscription(
            CameraInfo, p["camera_info_topic"], self._on_info, qos_profile("sensor_data", 5)
        )
        self.pub_markers = self.create_publisher(MarkerArray, p["markers_topic"], qos_profile("latched"))
        self.pub_pose = self.create_publisher(PoseStamped, p["pose_topic"], qos_profile("reliable", 50))
        self.pub_cam = self.create_publisher(PoseStamped, p["camera_pose_topic"], qos_profile("reliable", 50))
        self._last_warn = time.monotonic()
        self._mapper: threading.Thread | None = None  # the marker-map build in progress
        self.create_timer(p["map_period"], self._on_map_timer)
        self.create_timer(0.1, self._on_timer)

    # ------------------------------------------------------------ callbacks
    def _on_map_timer(self) -> None:
        if self._mapper is None or not self._mapper.is_alive():
            self._mapper = threading.Thread(target=self._map, name=f"{self.get_name()}_map", daemon=True)
            self._mapper.start()

    def destroy_node(self) -> None:
        if self._mapper is not None:
            self._mapper.join(timeout=30.0)  # a bundle adjustment in progress finishes first
        super().destroy_node()

    def _on_info(self, msg) -> None:
        if self.info is None:
            self.info = camera_info_from_ros(msg, self.p["camera_info_topic"])

    def _on_image(self, msg) -> None:
        self.n_images += 1
        if (self.n_images - 1) % max(1, int(self.p["step"])):
            return
        self.pending.append((msg, time.monotonic()))
        self._process()

    def _on_timer(self) -> None:
        self._process()
        now = time.monotonic()
        if now - self._last_warn > self.p["warn_period"]:
            self._last_warn = now
            if self.n_images == 0:
                self.get_logger().warning(f"no image received on {self.p['image_topic']} yet; waiting")
            elif self.info is None:
                self.get_logger().warning(f"no camera_info on {self.p['camera_info_topic']} yet; images wait")

    # ------------------------------------------------------------ the work
    def _start(self, optical_frame: str, waited: float) -> bool:
        from ..camera import CameraModel  # cv2: slow to import
        from .live_markers import ObservationLog  # cv2 + scipy: slow to import

        ready, self.base, T = self._mount(optical_frame, waited)
        if not ready:
            return False
        camera = CameraModel.from_camera_info(self.info)
        with self._lock:
            self.log = ObservationLog(camera, self.p["size"], self.p["dictionary"], T, source=self.get_name())
        return True

    def _mount(self, optical: str, waited: float) -> tuple[bool, str | None, np.ndarray | None]:
        """``(ready, base frame, T_base_optical)``; base and mount None when the chain is unknown."""
        late = waited >= self.p["mount_wait"]
        try:
            base = self.static_tf.base_frame(self.p["base_frame"])
            T = None if base is None else sensor_mount(self.static_tf.tree(), base, optical, "camera")
        except RecordingError as exc:
            if not late:
                return False, None, None
            problem = str(exc)
        else:
            if T is not None:
                return True, base, T
            if not late:
                return False, None, None
            problem = f"no TF received in {self.p['mount_wait']} s"
        self.get_logger().warning(
            f"{problem}: the robot's base and the camera mount are unknown, so only "
            f"{self.p['camera_pose_topic']} is published (publish the mount on /tf_static or set base_frame)"
        )
        return True, None, None

    def _process(self) -> None:
        while self.pending and self.info is not None:
            msg, received = self.pending[0]
            if self.log is None and not self._start(self.info.frame_id, time.monotonic() - received):
                return
            self.pending.popleft()
            stamp = stamp_to_sec(msg.header.stamp)
            image = image_from_msg(msg)
            with self._lock:
                self.log.add(stamp, image)
                mm = self.marker_map
                T_cam = self.log.locate_last(mm) if mm is not None else None
            if T_cam is not None:
                frame = self.p["map_frame"] or mm.frame_id
                self.pub_cam.publish(pose_stamped_msg(msg.header.stamp, T_cam, frame))
                if self.base is not None:
                    T_base = T_cam @ np.linalg.inv(self.log.T_base_cam)
                    self.pub_pose.publish(pose_stamped_msg(msg.header.stamp, T_base, frame))

    def _map(self) -> None:
        from ..marker_slam import MapperConfig, build_marker_map  # cv2 + scipy: slow to import

        with self._lock:
            if self.log is None or self.log.n_frames == self.mapped_frames:
                return
            n = self.log.n_frames
            obs = self.log.observations(n)
        t0 = time.perf_counter()
        try:
            config = MapperConfig(
                bundle=self.options,
                keyframe_step=int(self.p["keyframe_step"]) or None,
                on_inconsistent="drop" if self.p["drop_inconsistent"] else "raise",
                walls=self.p["constrain"],
            )
            res = build_marker_map(obs, config)
        except MarkerError as exc:
            self.get_logger().info(f"no marker map yet from {n} frames: {exc}")
            self.mapped_frames = n
            return
        except Exception as exc:  # noqa: BLE001 — a failed build must not end the node; the next period retries
            self.get_logger().error(f"marker map from {n} frames failed: {type(exc).__name__}: {exc}")
            self.mapped_frames = n
            return
        self.map_seconds.append(time.perf_counter() - t0)
        frame = self.p["map_frame"] or res.map.frame_id
        self.pub_markers.publish(marker_array_msg(float(obs.stamps[-1]), res.map, frame))
        with self._lock:  # after publishing: mapped_frames == n means "the map of n frames is out"
            self.marker_map, self.mapped_frames = res.map, n
            self.n_maps += 1
