"""TF for the live nodes: ``tf2_ros`` on a native install, ``TransformStamped`` topics otherwise.

The PyPI wheels of ROS 2 Jazzy have no ``tf2_msgs`` / ``tf2_ros``.  So:

* when ``tf2_msgs`` imports (``/opt/ros/jazzy`` sourced), transforms go out
  through ``tf2_ros.TransformBroadcaster`` / ``StaticTransformBroadcaster`` on
  ``/tf`` / ``/tf_static`` and static ones are read from ``/tf_static``, as
  every ROS tool expects;
* otherwise each transform is one ``geometry_msgs/TransformStamped`` on
  :data:`FALLBACK_TF` (``/lego_slam/tf``) or :data:`FALLBACK_TF_STATIC`
  (``/lego_slam/tf_static``, reliable + transient local, depth 100, so a late
  node still gets the mounts).  The bag player republishes a recording's
  ``/tf_static`` there; RViz2 does not read these topics, so set its fixed
  frame to the frame of the topic you display (``odom``, ``map``).

Examples
--------
>>> FALLBACK_TF_STATIC
'/lego_slam/tf_static'
"""

from __future__ import annotations

import threading

import numpy as np

from ..core.errors import RecordingError
from ..io.tf import TFBuffer
from .convert import transform_from_msg, transform_stamped_msg

__all__ = ["FALLBACK_TF", "FALLBACK_TF_STATIC", "tf2_available", "StaticTransforms", "TransformSink"]

FALLBACK_TF = "/lego_slam/tf"
FALLBACK_TF_STATIC = "/lego_slam/tf_static"


def tf2_available() -> bool:
    """True when ``tf2_msgs`` and ``tf2_ros`` import (a native ROS 2 install)."""
    try:
        import tf2_msgs.msg  # optional ROS 2 extra (probe)  # noqa: F401
        import tf2_ros  # optional ROS 2 extra (probe)  # noqa: F401
    except ImportError:
        return False
    return True


def static_qos():
    """Reliable, transient local, depth 100: every static transform reaches late subscribers."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # optional ROS 2 extra

    return QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )


class StaticTransforms:
    """Static transforms received so far (``/tf_static`` or the fallback topic), looked up by frame.

    Thread-safe: the executor thread adds transforms while a node's worker thread looks
    them up (one lock around the buffer).

    Parameters
    ----------
    node : rclpy.node.Node
    use_tf2 : bool, optional
        Force one path (default: ``tf2_available()``).
    """

    def __init__(self, node, use_tf2: bool | None = None) -> None:
        self.node = node
        self.buffer = TFBuffer("live /tf_static")
        self._lock = threading.Lock()
        self.use_tf2 = tf2_available() if use_tf2 is None else use_tf2
        if self.use_tf2:
            from tf2_msgs.msg import TFMessage  # optional ROS 2 extra

            self.sub = node.create_subscription(TFMessage, "/tf_static", self._on_tf_message, static_qos())
        else:
            from geometry_msgs.msg import TransformStamped  # optional ROS 2 extra

            self.sub = node.create_subscription(
                TransformStamped, FALLBACK_TF_STATIC, self._on_transform, static_qos()
            )

    def _on_tf_message(self, msg) -> None:
        for t in msg.transforms:
            self._on_transform(t)

    def _on_transform(self, msg) -> None:
        _, parent, child, T = transform_from_msg(msg)
        try:
            with self._lock:
                self.buffer.add_static(parent, child, T)
        except RecordingError as exc:
            self.node.get_logger().warning(f"static transform {parent} -> {child} ignored: {exc}")

    def lookup(self, target: str, source: str) -> np.ndarray | None:
        """``T_target_source`` (4×4), or None while the frames are not connected."""
        if target == source:
            return np.eye(4)
        try:
            with self._lock:
                return self.buffer.lookup(target, source)
        except RecordingError:
            return None


class TransformSink:
    """Publish dynamic (and static) transforms: ``tf2_ros`` broadcasters, or the fallback topics."""

    def __init__(self, node, use_tf2: bool | None = None) -> None:
        self.use_tf2 = tf2_available() if use_tf2 is None else use_tf2
        if self.use_tf2:
            import tf2_ros  # optional ROS 2 extra

            self.dynamic = tf2_ros.TransformBroadcaster(node)
            self.static = tf2_ros.StaticTransformBroadcaster(node)
        else:
            from geometry_msgs.msg import TransformStamped  # optional ROS 2 extra

            self.dynamic = node.create_publisher(TransformStamped, FALLBACK_TF, 100)
            self.static = node.create_publisher(TransformStamped, FALLBACK_TF_STATIC, static_qos())

    def send(self, stamp, parent: str, child: str, T: np.ndarray, *, static: bool = False) -> None:
        """Publish ``T_parent_child`` (4×4) at ``stamp`` (seconds or a ``Time``)."""
        msg = transform_stamped_msg(stamp, parent, child, T)
        pub = self.static if static else self.dynamic
        if self.use_tf2:
            pub.sendTransform(msg)
        else:
            pub.publish(msg)
