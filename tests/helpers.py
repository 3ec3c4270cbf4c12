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


def aruco_scene(
    rng: np.random.Generator, gamma: float, *, inverted: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """A blurred, noisy, gamma-encoded 320x240 image with markers inside and touching its border.

    With ``inverted``, one more marker white on black (its sides' gradients have the other sign).
    Returns the image and the (N, 4, 2) corners OpenCV's polygon would roughly give (true corners
    moved by up to a pixel), TL, TR, BR, BL.
    """
    import cv2  # OpenCV: slow to import, only the ArUco tests need it

    from lego_slam.aruco.dictionary import get_dictionary

    d = get_dictionary("DICT_4X4_50")
    img = np.full((240, 320), 220.0)
    quads = []
    layout = [(40, 40, 60), (150, 100, 48), (1, 150, 70), (259, 1, 60)] + (
        [(200, 170, 44)] if inverted else []
    )
    for k, (x0, y0, side) in enumerate(layout):
        marker = cv2.aruco.generateImageMarker(d, k, side).astype(float)
        if k == 4:
            marker = 255.0 - marker
            img[y0 - 8 : y0 + side + 8, x0 - 8 : x0 + side + 8] = 20.0
        xs, ys = slice(max(x0, 0), min(x0 + side, 320)), slice(max(y0, 0), min(y0 + side, 240))
        img[ys, xs] = marker[ys.start - y0 : ys.stop - y0, xs.start - x0 : xs.stop - x0]
        true = np.array([[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]], float) - 0.5
        quads.append(true + rng.uniform(-1.0, 1.0, (4, 2)))
    img = cv2.GaussianBlur(img, (0, 0), 0.9) + rng.normal(0.0, 2.0, img.shape)
    img = 255.0 * (np.clip(img, 0, 255) / 255.0) ** (1 / gamma)
    return np.clip(img, 0, 255).astype(np.uint8), np.array(quads, np.float32)
