"""Typed, numpy-backed streams returned by :func:`lego_slam.io.open_recording`.

Every stream holds one topic (or one CARMEN record type).  Times are
seconds (float64, the sensor's header stamp where one exists), lengths
metres, angles radians, frames as in the recording.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np


@dataclass
class ScanStream:
    """Planar laser scans.

    Attributes
    ----------
    stamps : (N,) float64
        Time of the first beam of each scan, seconds.
    ranges : (N, B) float32
        Ranges in metres as recorded; invalid readings (no return, NaN, inf,
        0, outside ``[range_min, range_max]``) are kept as recorded — use
        :meth:`valid` for the mask.
    angles : (B,) float64
        Beam angles in the laser frame, radians, counter-clockwise from +x.
    range_min, range_max : float
        Usable range limits, metres.
    frame_id : str
        Laser frame (``"laser"``).
    topic : str
        Topic or record name.
    intensities : (N, B) float32 or None
    time_increment, scan_time : float
        Seconds between beams and between scans, as the driver reported.
    poses : (N, 3) float64 or None
        For logs that store a pose with every scan (CARMEN ``FLASER``): the
        robot pose ``[x, y, yaw]`` in the log's odometry (or corrected) frame.
    odom_poses : (N, 3) float64 or None
        CARMEN only: the second pose triple of each laser line (raw odometry).
    metadata : dict
        Format-specific extras (e.g. ``no_return_value``, BreezySLAM's
        ``ignored_edge_beams``).
    """

    stamps: np.ndarray
    ranges: np.ndarray
    angles: np.ndarray
    range_min: float
    range_max: float
    frame_id: str = "laser"
    topic: str = "/scan"
    intensities: np.ndarray | None = None
    time_increment: float = 0.0
    scan_time: float = 0.0
    poses: np.ndarray | None = None
    odom_poses: np.ndarray | None = None
    metadata: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.stamps)

    @property
    def n_beams(self) -> int:
        return int(self.ranges.shape[1]) if self.ranges.ndim == 2 else 0

    @property
    def angle_min(self) -> float:
        return float(self.angles[0])

    @property
    def angle_max(self) -> float:
        return float(self.angles[-1])

    @property
    def angle_increment(self) -> float:
        return float(self.angles[1] - self.angles[0]) if len(self.angles) > 1 else 0.0

    def valid(self) -> np.ndarray:
        """``(N, B)`` bool: finite ranges inside ``[range_min, range_max]`` (exclusive of 0)."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r > 0) & (r >= self.range_min) & (r <= self.range_max)


@dataclass
class OdometryStream:
    """Planar odometry (``nav_msgs/Odometry`` or CARMEN ``ODOM``).

    Attributes
    ----------
    stamps : (N,) float64
    poses : (N, 3) float64
        ``[x, y, yaw]`` of ``child_frame_id`` in ``frame_id``.
    velocities : (N, 3) float64
        ``[vx, vy, wz]`` in the child frame (m/s, m/s, rad/s).
    z : (N,) float64
        Height, metres (0 for planar logs).
    """

    stamps: np.ndarray
    poses: np.ndarray
    velocities: np.ndarray
    frame_id: str = "odom"
    child_frame_id: str = "base_link"
    topic: str = "/odom"
    z: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.stamps)


@dataclass
class JointStateStream:
    """Wheel joint states (``sensor_msgs/JointState``) or encoder counters.

    Attributes
    ----------
    stamps : (N,) float64
    names : list of str
        Joint names, one per column.
    positions : (N, J) float64
        Radians (for encoder counters: ticks, see ``units``).
    velocities : (N, J) float64
        Radians per second (NaN where not recorded).
    units : str
        ``"rad"`` or ``"ticks"``.
    """

    stamps: np.ndarray
    names: list[str]
    positions: np.ndarray
    velocities: np.ndarray
    topic: str = "/joint_states"
    units: str = "rad"

    def __len__(self) -> int:
        return len(self.stamps)

    def column(self, name: str) -> int:
        """Index of joint ``name``; raises ``KeyError`` listing the known names."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"joint {name!r} not in {self.names}") from None


@dataclass
class ImuStream:
    """``sensor_msgs/Imu``.

    Attributes
    ----------
    stamps : (N,) float64
    orientations : (N, 4) float64
        ``[qx, qy, qz, qw]`` (NaN where the driver reports none).
    angular_velocity : (N, 3) float64
        rad/s in ``frame_id``.
    linear_acceleration : (N, 3) float64
        m/s² in ``frame_id``.
    """

    stamps: np.ndarray
    orientations: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    frame_id: str = "imu_link"
    topic: str = "/imu"

    def __len__(self) -> int:
        return len(self.stamps)


@dataclass
class CameraInfo:
    """``sensor_msgs/CameraInfo`` of one camera.

    Attributes
    ----------
    width, height : int
        Image size, pixels.
    K : (3, 3) float64
        Intrinsic matrix, pixels.
    D : (k,) float64
        Distortion coefficients for ``distortion_model``.
    distortion_model : str
        ``"plumb_bob"`` (k1, k2, p1, p2, k3) or ``"rational_polynomial"``.
    R : (3, 3) float64
    P : (3, 4) float64
    frame_id : str
        Optical frame (``camera_color_optical_frame``): x right, y down, z forward.
    """

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    distortion_model: str = "plumb_bob"
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    P: np.ndarray | None = None
    frame_id: str = "camera_color_optical_frame"
    topic: str = "/camera/camera/color/camera_info"
    stamp: float = 0.0


@dataclass
class ImageStream:
    """Camera images, decoded on demand (a long camera bag is never held in memory).

    Attributes
    ----------
    stamps : (N,) float64
    topic, frame_id : str
    encoding : str
        ``"jpeg"``/``"png"`` for ``CompressedImage``, else the raw ``Image``
        encoding (``"bgr8"``, ``"rgb8"``, ``"mono8"``, ...).
    compressed : bool
    loader : callable
        ``loader(indices) -> iterator of (index, message)`` in increasing index
        order, reading only the time range of the requested frames; set by the
        reader.  Use :meth:`frame`, :meth:`frames` or iteration instead.
    decoder : callable
        ``decoder(message) -> (H, W, 3) uint8 BGR`` or ``(H, W)`` for mono
        (uint16/float32 for depth encodings).
    """

    stamps: np.ndarray
    topic: str
    frame_id: str
    encoding: str
    compressed: bool
    loader: Callable[[list[int]], Iterator[tuple[int, object]]] = field(repr=False)
    decoder: Callable[[object], np.ndarray] = field(repr=False)

    def __len__(self) -> int:
        return len(self.stamps)

    def frame(self, index: int) -> np.ndarray:
        """Decode frame ``index`` (BGR ``uint8``)."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"{self.topic}: frame {index} out of range (0..{len(self) - 1})")
        index %= len(self)
        for _, raw in self.loader([index]):
            return self.decoder(raw)
        raise IndexError(f"{self.topic}: frame {index} could not be read")

    def frames(self, indices=None) -> Iterator[tuple[float, np.ndarray]]:
        """Yield ``(stamp, image)`` for ``indices`` (default: all), streaming, in order."""
        idx = list(range(len(self))) if indices is None else sorted(int(i) for i in indices)
        for i, raw in self.loader(idx):
            yield float(self.stamps[i]), self.decoder(raw)

    def __iter__(self) -> Iterator[tuple[float, np.ndarray]]:
        return self.frames()


@dataclass
class TopicInfo:
    """One topic (or record type) of a recording, for ``lego-slam info``."""

    name: str
    msgtype: str
    count: int
    first: float = float("nan")
    last: float = float("nan")
