"""The simulated EV3 differential-drive robot: true motion, wheel encoders, gyro, driver odometry.

Motion chain, as on the real robot:

1. the person at the keyboard sends a twist ``(v, w)`` (``cmd_vel``);
2. the driver turns it into wheel speeds with the **nominal** geometry, the
   EV3 motors ramp to them (acceleration limits);
3. the wheels move the robot with the **true** geometry (radii and track
   differ from nominal) and a little random slip → ground truth;
4. the encoders count whole degrees of wheel rotation; the driver integrates
   the counts with the nominal geometry → ``/odom`` (drifts);
5. the EV3 gyro measures the true yaw rate with scale error, bias, bias
   drift and noise, quantised to 1 deg/s (rate) and 1 deg (angle) → ``/imu``.

Frames: ground truth is ``base_link`` in ``map``; driver odometry is
``base_link`` in ``odom`` (``odom`` = where the robot started).  Angles are
counter-clockwise positive (ROS convention; the EV3 gyro counts clockwise,
the driver flips the sign).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core.errors import LegoSlamError
from .params import GyroParams, RobotParams

#: controller(t, true_pose (3,)) -> (v_cmd m/s, w_cmd rad/s, finished)
Controller = Callable[[float, np.ndarray], tuple[float, float, bool]]


@dataclass
class DriveLog:
    """The true motion at the physics rate.

    Attributes
    ----------
    t : (N,) float
        Seconds from the start of the drive.
    poses : (N, 3) float
        True ``[x, y, yaw]`` of ``base_link`` in ``map`` (yaw unwrapped).
    wheel_angles : (N, 2) float
        True left/right wheel (motor shaft) angles, radians.
    wheel_speeds : (N, 2) float
        Left/right wheel angular speeds, rad/s.
    commands : (N, 2) float
        The teleop twist ``(v, w)`` in force.
    """

    t: np.ndarray
    poses: np.ndarray
    wheel_angles: np.ndarray
    wheel_speeds: np.ndarray
    commands: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def pose_at(self, t: np.ndarray) -> np.ndarray:
        """``(K, 3)`` true poses at times ``t`` (linear interpolation, yaw wrapped to (-pi, pi])."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.column_stack([np.interp(t, self.t, self.poses[:, k]) for k in range(3)])
        out[:, 2] = np.arctan2(np.sin(out[:, 2]), np.cos(out[:, 2]))
        return out

    def path_length(self) -> float:
        """Distance travelled by ``base_link``, metres."""
        return float(np.sum(np.linalg.norm(np.diff(self.poses[:, :2], axis=0), axis=1)))


def _ramp(current: float, target: float, limit: float) -> float:
    return current + float(np.clip(target - current, -limit, limit))


def simulate_drive(
    robot: RobotParams,
    controller: Controller,
    start: np.ndarray,
    rng: np.random.Generator,
    *,
    dt: float = 0.002,
    max_duration: float = 600.0,
) -> DriveLog:
    """Integrate the true motion of the robot under a teleop ``controller``.

    Parameters
    ----------
    robot : RobotParams
        Nominal geometry (used to turn commands into wheel speeds) and its errors.
    controller : callable
        ``controller(t, true_pose) -> (v, w, finished)``; called every step.
    start : (3,) float
        Start pose ``[x, y, yaw]`` in ``map``.
    rng : numpy.random.Generator
        Drives the wheel slip.
    dt : float
        Physics step, seconds.
    max_duration : float
        Raise if the controller has not finished by then.

    Returns
    -------
    DriveLog
    """
    r_nom, b_nom = robot.wheel_radius, robot.track_width
    r_true = np.array([robot.true_wheel_radius_left, robot.true_wheel_radius_right])
    b_true = robot.true_track_width
    n_max = int(max_duration / dt) + 1
    # slip: Ornstein-Uhlenbeck factor per wheel, std slip_std, correlation time slip_tau
    a = np.exp(-dt / robot.slip_tau)
    slip_noise = rng.normal(0.0, robot.slip_std * np.sqrt(1 - a * a), size=(n_max, 2))
    slip = rng.normal(0.0, robot.slip_std, size=2)

    t_log = np.empty(n_max)
    poses = np.empty((n_max, 3))
    angles = np.empty((n_max, 2))
    speeds = np.empty((n_max, 2))
    cmds = np.empty((n_max, 2))
    pose = np.asarray(start, dtype=float).copy()
    phi = np.zeros(2)
    v = w = 0.0
    dv, dw = robot.accel * dt, robot.turn_accel * dt
    for k in range(n_max):
        t = k * dt
        v_cmd, w_cmd, finished = controller(t, pose)
        t_log[k], poses[k], angles[k], cmds[k] = t, pose, phi, (v_cmd, w_cmd)
        if finished and v == 0.0 and w == 0.0:
            n = k + 1
            speeds[k] = 0.0
            break
        v, w = _ramp(v, v_cmd, dv), _ramp(w, w_cmd, dw)
        omega = np.array([(v - w * b_nom / 2) / r_nom, (v + w * b_nom / 2) / r_nom])
        speeds[k] = omega
        slip = a * slip + slip_noise[k]
        ground = r_true * omega * (1.0 + slip)
        vt, wt = (ground[0] + ground[1]) / 2, (ground[1] - ground[0]) / b_true
        mid = pose[2] + 0.5 * wt * dt
        pose = pose + np.array([vt * dt * np.cos(mid), vt * dt * np.sin(mid), wt * dt])
        phi = phi + omega * dt
    else:
        raise LegoSlamError(f"teleop scenario did not finish within {max_duration:.0f} s of simulated time")
    return DriveLog(t_log[:n], poses[:n], angles[:n], speeds[:n], cmds[:n])


def encoder_ticks(log: DriveLog, t: np.ndarray, ticks_per_rev: int) -> np.ndarray:
    """``(K, 2)`` int64 left/right encoder counts at times ``t`` (whole ticks, truncated like a counter)."""
    t = np.asarray(t, dtype=float)
    phi = np.column_stack([np.interp(t, log.t, log.wheel_angles[:, k]) for k in range(2)])
    return np.floor(phi / (2 * np.pi / ticks_per_rev) + 1e-9).astype(np.int64)


def driver_odometry(
    stamps: np.ndarray, ticks: np.ndarray, robot: RobotParams
) -> tuple[np.ndarray, np.ndarray]:
    """Dead reckoning as the EV3 driver does it: counts × nominal geometry, integrated.

    Parameters
    ----------
    stamps : (K,) float
        Times of the encoder readings, seconds.
    ticks : (K, 2) int
        Left/right counts at those times.
    robot : RobotParams
        Only the nominal ``wheel_radius``, ``track_width``, ``ticks_per_rev`` are used.

    Returns
    -------
    poses : (K, 3) float
        ``[x, y, yaw]`` of ``base_link`` in ``odom`` (starts at 0; yaw wrapped).
    velocities : (K, 3) float
        ``[vx, 0, wz]`` in ``base_link`` over the last interval (0 for the first).

    Examples
    --------
    >>> r = RobotParams(wheel_radius=0.03, track_width=0.1, ticks_per_rev=360)
    >>> p, _ = driver_odometry(np.array([0.0, 1.0]), np.array([[0, 0], [360, 360]]), r)
    >>> round(float(p[-1, 0]), 6)  # one wheel turn = 2 pi r forward
    0.188496
    """
    stamps = np.asarray(stamps, dtype=float)
    ticks = np.asarray(ticks)
    dist = np.diff(ticks, axis=0) * (2 * np.pi / robot.ticks_per_rev) * robot.wheel_radius
    ds = (dist[:, 0] + dist[:, 1]) / 2
    dth = (dist[:, 1] - dist[:, 0]) / robot.track_width
    yaw = np.concatenate([[0.0], np.cumsum(dth)])
    mid = yaw[:-1] + dth / 2
    x = np.concatenate([[0.0], np.cumsum(ds * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(ds * np.sin(mid))])
    poses = np.column_stack([x, y, np.arctan2(np.sin(yaw), np.cos(yaw))])
    dt = np.maximum(np.diff(stamps), 1e-6)
    vel = np.zeros((len(stamps), 3))
    vel[1:, 0] = ds / dt
    vel[1:, 2] = dth / dt
    return poses, vel


@dataclass
class GyroOutput:
    """What the EV3 gyro reports (yaw axis), ROS sign convention.

    Attributes
    ----------
    stamps : (K,) float
    rate : (K,) float
        Yaw rate, rad/s, quantised to ``rate_resolution_deg_s``.
    angle : (K,) float
        Integrated yaw since start, rad, quantised to ``angle_resolution_deg`` (unwrapped).
    bias : (K,) float
        The true bias at each sample, rad/s (for the record, not published).
    """

    stamps: np.ndarray
    rate: np.ndarray
    angle: np.ndarray
    bias: np.ndarray


def simulate_gyro(
    log: DriveLog, stamps: np.ndarray, gyro: GyroParams, rng: np.random.Generator
) -> GyroOutput:
    """EV3 gyro readings at ``stamps`` from the true yaw in ``log``.

    The sensor integrates its own (unquantised) rate internally and reports
    the angle in whole degrees, so the angle drifts with the bias while a
    rate below half a degree per second reads as zero.
    """
    stamps = np.asarray(stamps, dtype=float)
    yaw = np.interp(stamps, log.t, log.poses[:, 2])
    dt = np.diff(stamps, prepend=stamps[0] - 1.0 / gyro.rate_hz)
    true_rate = np.diff(yaw, prepend=yaw[0]) / dt
    deg = np.pi / 180
    walk = rng.normal(0.0, gyro.bias_walk_deg_s_sqrt_s * deg, size=len(stamps)) * np.sqrt(dt)
    bias = gyro.bias_deg_s * deg + np.cumsum(walk)
    measured = (
        (1.0 + gyro.scale_error) * true_rate + bias + rng.normal(0.0, gyro.noise_deg_s * deg, len(stamps))
    )
    internal = np.cumsum(measured * dt)
    internal -= internal[0]
    q_rate, q_angle = gyro.rate_resolution_deg_s * deg, gyro.angle_resolution_deg * deg
    return GyroOutput(
        stamps=stamps,
        rate=np.round(measured / q_rate) * q_rate,
        angle=np.round(internal / q_angle) * q_angle,
        bias=bias,
    )


def sensor_stamps(
    t0: float,
    t1: float,
    rate_hz: float,
    jitter: float,
    rng: np.random.Generator,
    *,
    offset: float | None = None,
) -> np.ndarray:
    """Header stamps of a sensor publishing at ``rate_hz`` between ``t0`` and ``t1`` with jitter.

    A random phase ``offset`` (default: uniform in one period) keeps sensors
    from being in lock-step; jitter (std, seconds) is clipped to a third of a
    period so stamps stay strictly increasing.
    """
    period = 1.0 / rate_hz
    if offset is None:
        offset = float(rng.uniform(0.0, period))
    nominal = np.arange(t0 + offset, t1, period)
    noise = np.clip(rng.normal(0.0, jitter, len(nominal)), -period / 3, period / 3)
    return np.clip(nominal + noise, t0, t1)
