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

from ..core import geometry as geo
from ..core.errors import RecordingError

__all__ = ["OdomBuffer"]


class OdomBuffer:
    """Wheel-odometry samples received so far, interpolated like :func:`odom_at`.

    Samples must arrive in time order (older ones are refused by :meth:`add`).
    The yaw is unwrapped as the samples arrive, with exactly the arithmetic of
    ``numpy.unwrap``, and the samples sit in growing numpy arrays, so
    :meth:`at` is one binary search (``numpy.interp``) whatever the number of
    samples, and gives bit for bit what :func:`odom_at` gives on the same
    samples.  The buffer keeps at most ``max_samples``; when it is full the
    oldest half is dropped (that changes the unwrapped yaw only by multiples
    of 2π, so interpolated poses change by rounding only).
    """

    def __init__(self, max_samples: int = 200_000) -> None:
        self.max_samples = int(max_samples)
        self._n = 0
        self._buf = np.empty((4, 1024))  # rows: stamp, x, y, unwrapped yaw
        self._yaw = 0.0  # the last raw yaw
        self._correction = 0.0  # numpy.unwrap's running sum of 2π corrections

    def __len__(self) -> int:
        return self._n

    @property
    def last_stamp(self) -> float:
        """Stamp of the newest sample (``-inf`` when empty), seconds."""
        return float(self._buf[0, self._n - 1]) if self._n else -np.inf

    def add(self, stamp: float, pose: ArrayLike) -> bool:
        """Append ``pose = [x, y, yaw]`` at ``stamp``; False (ignored) if not newer than the last one."""
        if self._n and not stamp > self._buf[0, self._n - 1]:
            return False
        x, y, yaw = np.asarray(pose, dtype=float).reshape(3)
        if self._n:  # numpy.unwrap, one step: period 2π, discont π, ±π kept with the step's sign
            d = yaw - self._yaw
            dmod = np.mod(d + np.pi, 2 * np.pi) - np.pi
            if dmod == -np.pi and d > 0:
                dmod = np.pi
            if not abs(d) < np.pi:
                self._correction += dmod - d
        self._yaw = yaw
        if self._n == self._buf.shape[1]:
            self._buf = np.concatenate([self._buf, np.empty_like(self._buf)], axis=1)
        self._buf[:, self._n] = (stamp, x, y, yaw + self._correction if self._n else yaw)
        self._n += 1
        if self._n > self.max_samples:
            half = self._n // 2
            self._buf[:, : self._n - half] = self._buf[:, half : self._n]
            self._n -= half
        return True

    def covers(self, stamp: float) -> bool:
        """True when a sample at or after ``stamp`` was received (interpolation needs nothing newer)."""
        return bool(self._n) and self._buf[0, self._n - 1] >= stamp

    def at(self, stamp: float) -> np.ndarray:
        """Pose ``(3,)`` at ``stamp`` (held at the ends), as :func:`odom_at` on the samples so far."""
        if not self._n:
            raise RecordingError("odometry buffer: no messages yet")
        t, x, y, yaw = self._buf[:, : self._n]
        if self._n == 1:
            return np.array([x[0], y[0], yaw[0]])
        out = np.array([np.interp(stamp, t, x), np.interp(stamp, t, y), np.interp(stamp, t, yaw)])
        out[2] = geo.wrap_angle(out[2])
        return out
