"""``open_recording``: one entry point for every recording format the kit reads.

Formats (found from the content, the name only breaks ties):

======================  =====================================================
ROS 2 bag               folder with ``metadata.yaml`` (mcap or sqlite3), or a
                        bare ``.mcap`` / ``.db3`` file
ROS 1 bag               ``.bag`` (format 2.0; a broken index is tolerated)
CARMEN log              ``.clf`` / ``.log``, plain, ``.gz``, ``.bz2`` or ``.xz``
BreezySLAM log          ``.dat`` (one line per scan, see :mod:`lego_slam.io.breezyslam`)
======================  =====================================================
"""

from __future__ import annotations

import os
from pathlib import Path

from ..core.errors import RecordingError
from .breezyslam import read_breezyslam
from .carmen import read_carmen
from .recording import Recording
from .ros1 import read_ros1
from .ros2 import read_ros2

_MCAP_MAGIC = b"\x89MCAP"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V"
_CARMEN_SUFFIXES = {".clf", ".log", ".carmen"}
_COMPRESSED = {".gz", ".bz2", ".xz"}


def detect_format(path: str | os.PathLike[str]) -> str:
    """``"ros2"``, ``"ros1"``, ``"carmen"`` or ``"breezyslam"`` for ``path``; RecordingError otherwise."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or folder")
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return "ros2"
        files = [f for f in p.iterdir() if f.suffix in (".mcap", ".db3")]
        if files:
            return "ros2"
        raise RecordingError(
            f"{p.name}: folder is not a ROS 2 bag (no metadata.yaml, no .mcap or .db3 file inside)"
        )
    try:
        with open(p, "rb") as f:
            head = f.read(64)
    except OSError as exc:
        raise RecordingError(f"{p.name}: cannot read ({exc.strerror})") from None
    if not head:
        raise RecordingError(f"{p.name}: the file is empty")
    if head.startswith(_MCAP_MAGIC) or head.startswith(_SQLITE_MAGIC):
        return "ros2"
    if head.startswith(_ROS1_MAGIC):
        return "ros1"
    suffixes = [s.lower() for s in p.suffixes]
    core = (
        suffixes[-2]
        if len(suffixes) >= 2 and suffixes[-1] in _COMPRESSED
        else (suffixes[-1] if suffixes else "")
    )
    if core in (".mcap", ".db3", ".bag"):
        raise RecordingError(f"{p.name}: not a valid {core[1:]} file (its header is missing or corrupt)")
    if core in _CARMEN_SUFFIXES:
        return "carmen"
    if core == ".dat":
        return "breezyslam"
    if head.startswith((b"\x1f\x8b", b"BZh", b"\xfd7zXZ")):
        return "carmen"
    text = head.decode("latin-1")
    first = text.split(None, 1)[0] if text.split() else ""
    if first in ("#", "PARAM", "FLASER", "RLASER", "ODOM", "ROBOTLASER1", "SYNC") or text.startswith("#"):
        return "carmen"
    raise RecordingError(
        f"{p.name}: unknown recording format (expected a ROS 2 bag folder, .mcap, .db3, ROS 1 .bag, "
        "CARMEN .clf/.log[.gz|.bz2] or BreezySLAM .dat)"
    )


def open_recording(path: str | os.PathLike[str]) -> Recording:
    """Open a recording and return its typed streams.

    Parameters
    ----------
    path : str or PathLike
        ROS 2 bag folder, bare ``.mcap``/``.db3``, ROS 1 ``.bag``, CARMEN log
        or BreezySLAM ``.dat``.  The input is never modified.

    Returns
    -------
    Recording
        See :class:`lego_slam.io.recording.Recording`.

    Raises
    ------
    RecordingError
        Missing path, unknown format, corrupt or truncated file; the message
        names the file and the problem.
    """
    p = Path(path)
    fmt = detect_format(p)
    if fmt == "carmen":
        return read_carmen(p)
    if fmt == "breezyslam":
        return read_breezyslam(p)
    if fmt == "ros1":
        return read_ros1(p)
    return read_ros2(p)
