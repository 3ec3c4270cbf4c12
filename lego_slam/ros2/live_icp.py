"""Wheel odometry as it arrives, for the live lidar odometry.

The lidar odometry itself is :class:`lego_slam.icp.odometry.LidarOdometry`:
the offline :func:`~lego_slam.icp.odometry.lidar_odometry` is that class
over a whole recording, and the ``icp_odometry`` node feeds it one
``LaserScan`` at a time, so both give the same trajectory by construction.
What the node needs on top is the prior: :class:`OdomBuffer` is the live
counterpart of :func:`~lego_slam.icp.odometry.odom_at`; it interpolates wheel
odometry at a scan time exactly as the offline function does (unwrapped yaw,
held at the ends), using only the messages received so far.

No ROS import here: this module is plain numpy and is tested offline.

Examples
--------
>>> import numpy as np
>>> buf = OdomBuffer()
>>> buf.add(0.0, [0.0, 0.0, 3.1]), buf.add(1.0, [1.0, 0.0, -3.1])
(True, True)
>>> bool(buf.covers(0.5)), bool(buf.covers(1.5))
(True, False)
>>> x, y, yaw = buf.at(0.5)   # across ±pi the yaw is interpolated the short way
>>> float(x), round(abs(float(yaw)), 4)
(0.5, 3.1416)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..icp.odometry import odom_at
from ..io.types import OdometryStream

__all__ = ["OdomBuffer"]


class OdomBuffer:
    """Wheel-odometry samples received so far, interpolated like :func:`odom_at`.

    Samples must arrive in time order (older ones are refused by :meth:`add`).
    The buffer keeps at most ``max_samples``; when it is full the oldest half
    is dropped (that changes the unwrapped yaw only by multiples of 2π, so
    interpolated poses change by rounding only).
    """

    def __init__(self, max_samples: int = 200_000) -> None:
        self.max_samples = int(max_samples)
        self._t: list[float] = []
        self._p: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._t)

    @property
    def last_stamp(self) -> float:
        """Stamp of the newest sample (``-inf`` when empty), seconds."""
        return self._t[-1] if self._t else -np.inf

    def add(self, stamp: float, pose: ArrayLike) -> bool:
        """Append ``pose = [x, y, yaw]`` at ``stamp``; False (ignored) if not newer than the last one."""
        if self._t and not stamp > self._t[-1]:
            return False
        self._t.append(float(stamp))
        self._p.append(np.asarray(pose, dtype=float).reshape(3))
        if len(self._t) > self.max_samples:
            half = len(self._t) // 2
            del self._t[:half], self._p[:half]
        return True

    def covers(self, stamp: float) -> bool:
        """True when a sample at or after ``stamp`` was received (interpolation needs nothing newer)."""
        return bool(self._t) and self._t[-1] >= stamp

    def at(self, stamp: float) -> np.ndarray:
        """Pose ``(3,)`` at ``stamp`` (held at the ends), as :func:`odom_at` on the samples so far."""
        stream = OdometryStream(
            np.asarray(self._t), np.asarray(self._p).reshape(-1, 3), np.zeros((len(self), 3))
        )
        return odom_at(stream, np.array([stamp]))[0]
