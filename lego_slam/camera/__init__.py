"""The pinhole camera with lens distortion: intrinsics, ROS/OpenCV calibration files, undistortion.

* :mod:`lego_slam.camera.model` — :class:`CameraModel` (``K``, ``D``, size, ``R``, ``P``).

Calibrating a camera from board images is :mod:`lego_slam.calibration`.
"""

from .model import MODELS, CameraModel

__all__ = ["MODELS", "CameraModel"]
