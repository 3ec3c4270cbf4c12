"""Shared by several test files: what a recorded bag must hold, and hand-made ROS messages."""

from __future__ import annotations

import time

import numpy as np

#: topic → message type of a recording of the (simulated or real) robot, as ``ros2 bag record`` stores it
ROBOT_BAG_TYPES = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry",
    "/imu": "sensor_msgs/msg/Imu",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/camera/camera/color/image_raw/compressed": "sensor_msgs/msg/CompressedImage",
    "/camera/camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
    "/ground_truth": "geometry_msgs/msg/PoseStamped",
}


def laser_scan(types, header, ranges, *, angle_min: float, angle_max: float, range_max: float):
    """A ``sensor_msgs/LaserScan`` built with a rosbags typestore's ``types`` (ROS 1 or ROS 2).

    The beams ``ranges`` (B,) float32 span ``angle_min..angle_max`` (radians, both ends
    included); range_min 0.05 m, scan_time 0.1 s, no intensities.
    """
    return types["sensor_msgs/msg/LaserScan"](
        header=header,
        angle_min=angle_min,
        angle_max=angle_max,
        angle_increment=(angle_max - angle_min) / (len(ranges) - 1),
        time_increment=0.0,
        scan_time=0.1,
        range_min=0.05,
        range_max=range_max,
        ranges=ranges,
        intensities=np.zeros(0, np.float32),
    )


#: a valid WELCOME geometry of the EV3 protocol (what a hand-made brick announces)
EV3_WELCOME = dict(
    wheel_radius=0.028,
    track_width=0.125,
    ticks_per_rev=360,
    state_rate_hz=50,
    watchdog_s=0.5,
    max_wheel_speed=900,
)


def wait_until(pred, timeout: float, step: float = 0.01) -> bool:
    """Poll ``pred()`` every ``step`` seconds for at most ``timeout`` seconds; its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()


def logged(caplog, text: str) -> bool:
    """Whether any captured log record's message contains ``text``."""
    return any(text in r.getMessage() for r in caplog.records)
