"""ROS 2 bags: a folder with ``metadata.yaml`` (mcap or sqlite3), or a bare ``.mcap`` / ``.db3`` file.

Read through rosbags' ``AnyReader`` with the Jazzy typestore as fallback for
bags without embedded message definitions; see :mod:`lego_slam.io.rosbag`
for what is read and how images stay lazy.
"""

from __future__ import annotations

from pathlib import Path

from .recording import Recording
from .rosbag import AnyReaderSource, read_bag


def read_ros2(path: str | Path) -> Recording:
    """Open a ROS 2 bag (folder, ``.mcap`` or ``.db3``) as a :class:`Recording` (format ``"ros2"``)."""
    path = Path(path)
    return read_bag(path, "ros2", lambda: AnyReaderSource(path))
