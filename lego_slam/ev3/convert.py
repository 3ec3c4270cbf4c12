"""Brick STATE frames → what the robot driver publishes: joint states, odometry, gyro yaw.

:class:`StateConverter` is the arithmetic of the ``lego_driver`` node and of
``lego-slam ev3 record`` (the two publish the same numbers):

* joint positions ``ticks · 2π / ticks_per_rev`` (rad), velocities from the
  brick's wheel speeds (rad/s), names ``left_wheel_joint``/``right_wheel_joint``;
* odometry: dead reckoning of the encoder counts with the brick's **nominal**
  geometry, the midpoint rule of :func:`lego_slam.sim.robot.driver_odometry`
  (so a recording through the simulated brick has the same ``/odom`` as the
  simulator would compute), ``base_link`` in ``odom``, twist over the last
  interval;
* gyro: yaw and yaw rate counter-clockwise positive (the EV3 counts
  clockwise), yaw measured from the first STATE;
* stamps: brick time mapped onto the laptop's wall clock with the smallest
  ``received − t_brick`` seen (the least-delayed frame), kept strictly increasing.

After a reconnect (a new ``connection`` number) the counts and the gyro angle
are re-based: the pose, the joint angles and the yaw continue where they
were (the brick program may have restarted and reset its counters).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .client import BrickState
from .protocol import FLAG_WATCHDOG

DEG = np.pi / 180.0

# covariances as in the simulated bags (lego_slam.sim.record.write_bag), row-major
ODOM_POSE_COV = np.diag([2e-3, 2e-3, 1e6, 1e6, 1e6, 5e-3])
ODOM_TWIST_COV = np.diag([1e-3, 1e6, 1e6, 1e6, 1e6, 5e-3])
#: EV3 gyro: 1 deg angle steps; rate: 1 deg/s steps + 0.3 deg/s noise
IMU_ORIENTATION_COV = np.diag([1e6, 1e6, DEG**2])
IMU_ANGULAR_VELOCITY_COV = np.diag([1e6, 1e6, DEG**2 / 12 + (0.3 * DEG) ** 2])
#: REP 145: no accelerometer on the EV3 gyro (first element -1)
IMU_NO_ACCELERATION = np.array([-1.0, 0, 0, 0, 0, 0, 0, 0, 0])


@dataclass(frozen=True)
class Sample:
    """One converted STATE.

    Attributes
    ----------
    stamp : float
        Laptop clock, seconds.
    joint_positions, joint_velocities : (2,) float
        Left/right wheel, rad and rad/s.
    pose : (3,) float
        ``[x, y, yaw]`` of ``base_link`` in ``odom`` (m, rad, yaw wrapped).
    velocity : (3,) float
        ``[vx, vy=0, wz]`` in ``base_link``.
    gyro_yaw, gyro_rate : float
        Rad and rad/s, counter-clockwise (yaw unwrapped, from the first STATE).
    watchdog : bool
        The brick's watchdog had stopped the motors.
    """

    stamp: float
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    gyro_yaw: float
    gyro_rate: float
    watchdog: bool


class StateConverter:
    """Stateful converter; feed it every :class:`BrickState` in order.

    Parameters
    ----------
    geometry : dict
        ``wheel_radius``, ``track_width`` (m), ``ticks_per_rev`` (the WELCOME of the brick).

    Examples
    --------
    >>> g = {"wheel_radius": 0.03, "track_width": 0.1, "ticks_per_rev": 360}
    >>> c = StateConverter(g)
    >>> s0 = BrickState(0, 5.0, 100.0, (0, 0), (0.0, 0.0), 0, 0, 0, 1)
    >>> s1 = BrickState(1, 6.0, 101.0, (360, 360), (360.0, 360.0), 0, 0, 0, 1)
    >>> _ = c.update(s0); out = c.update(s1)
    >>> round(float(out.pose[0]), 6), out.stamp   # one wheel turn = 2 pi r, one second later
    (0.188496, 101.0)
    """

    def __init__(self, geometry: dict) -> None:
        self.geometry = dict(geometry)
        self.tick = 2 * np.pi / float(geometry["ticks_per_rev"])
        self.r = float(geometry["wheel_radius"])
        self.b = float(geometry["track_width"])
        self.x = self.y = self.yaw = 0.0
        self._conn: int | None = None
        self._ticks: np.ndarray | None = None
        self._t: float | None = None
        self._joint = np.zeros(2)  # radians accumulated over every connection
        self._gyro_base = 0.0  # yaw (rad) accumulated before the current connection
        self._gyro_first = 0
        self._gyro_yaw = 0.0
        self._offset: float | None = None
        self._last_stamp = -np.inf

    @property
    def offset(self) -> float:
        """Current ``laptop − brick`` clock offset, seconds (0 before the first STATE)."""
        return 0.0 if self._offset is None else float(self._offset)

    def update(self, s: BrickState) -> Sample:
        ticks = np.array(s.ticks, dtype=np.int64)
        if s.connection != self._conn:  # first state or a reconnect: re-base counters
            self._conn, self._ticks, self._t = s.connection, ticks, None
            self._gyro_base, self._gyro_first = self._gyro_yaw, s.gyro_angle
            self._offset = None
        dticks = ticks - self._ticks
        dist = dticks * self.tick * self.r
        ds = (dist[0] + dist[1]) / 2
        dth = (dist[1] - dist[0]) / self.b
        mid = self.yaw + dth / 2
        self.x += ds * np.cos(mid)
        self.y += ds * np.sin(mid)
        self.yaw += dth
        velocity = np.zeros(3)
        if self._t is not None:
            dt = max(s.t_brick - self._t, 1e-6)
            velocity[0], velocity[2] = ds / dt, dth / dt
        self._joint = self._joint + dticks * self.tick
        self._ticks, self._t = ticks, s.t_brick
        self._gyro_yaw = self._gyro_base - (s.gyro_angle - self._gyro_first) * DEG
        offset = s.received - s.t_brick
        self._offset = offset if self._offset is None else min(self._offset, offset)
        stamp = max(s.t_brick + self._offset, self._last_stamp + 1e-6)
        self._last_stamp = stamp
        return Sample(
            stamp=float(stamp),
            joint_positions=self._joint.copy(),
            joint_velocities=np.array(s.speeds, dtype=float) * self.tick,
            pose=np.array([self.x, self.y, float(np.arctan2(np.sin(self.yaw), np.cos(self.yaw)))]),
            velocity=velocity,
            gyro_yaw=float(self._gyro_yaw),
            gyro_rate=float(-s.gyro_rate * DEG),
            watchdog=bool(s.flags & FLAG_WATCHDOG),
        )
