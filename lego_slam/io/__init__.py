"""Reading and writing recordings: ROS 2 bags, ROS 1 bags, CARMEN and BreezySLAM logs.

Usage::

    from lego_slam.io import open_recording
    rec = open_recording(lego_slam.core.data.path("bags/room_loop"))
    scans = rec.scan()          # ScanStream: stamps (N,), ranges (N, B) float32, angles (B,)
    T = rec.tf.lookup("odom", "laser", scans.stamps[0])

The bag writer is :class:`lego_slam.io.writer.BagWriter` (rosbags is
imported only when a bag is opened or written).
"""

from .reader import detect_format, open_recording
from .recording import Recording
from .tf import TFBuffer
from .types import (
    CameraInfo,
    ImageStream,
    ImuStream,
    JointStateStream,
    OdometryStream,
    ScanStream,
    TopicInfo,
)
from .writer import BagWriter

__all__ = [
    "BagWriter",
    "CameraInfo",
    "ImageStream",
    "ImuStream",
    "JointStateStream",
    "OdometryStream",
    "Recording",
    "ScanStream",
    "TFBuffer",
    "TopicInfo",
    "detect_format",
    "open_recording",
]
