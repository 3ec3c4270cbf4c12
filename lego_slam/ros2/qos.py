"""QoS profiles as real drivers use them, and by name for ROS parameters.

* ``"sensor_data"`` — best effort, keep last 5, volatile: ``urg_node``, the
  RealSense driver and ``rclpy.qos.qos_profile_sensor_data`` (a best-effort
  subscriber also accepts a reliable publisher);
* ``"reliable"`` — reliable, keep last ``depth``: odometry, paths, markers,
  and lossless replay in tests;
* ``"latched"`` — reliable, transient local, keep last 1: ``/map`` like
  ``map_server`` and ``slam_toolbox``, ``/tf_static`` (a late subscriber gets
  the last message).

Examples
--------
>>> QOS_NAMES
('sensor_data', 'reliable', 'latched')
"""

from __future__ import annotations

from .runtime import require_rclpy

__all__ = ["QOS_NAMES", "qos_profile"]

QOS_NAMES = ("sensor_data", "reliable", "latched")


def qos_profile(name: str, depth: int = 5):
    """An ``rclpy.qos.QoSProfile`` for ``name`` (one of :data:`QOS_NAMES`) with history ``depth``."""
    require_rclpy("QoS profiles")
    # optional ROS 2 extra
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if name not in QOS_NAMES:
        raise ValueError(f"unknown QoS {name!r}: use one of {QOS_NAMES}")
    if name == "latched":
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1, int(depth)),
        reliability=ReliabilityPolicy.BEST_EFFORT if name == "sensor_data" else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
