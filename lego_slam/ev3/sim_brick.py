"""A simulated EV3 brick: the brick program's own loop over the kit's robot model, on 127.0.0.1.

:class:`SimulatedEV3` is a ``hardware`` object for
:class:`lego_slam.ev3.brick_server.BrickServer`: the wheels follow the set-points
through the motor ramps of :class:`~lego_slam.sim.params.RobotParams`
(``accel``, ``turn_accel``), move the robot with the **true** geometry and
the Ornstein–Uhlenbeck wheel slip of :func:`lego_slam.sim.robot.simulate_drive`
(same equations, same physics step), the encoders count whole degrees and the
gyro has the bias, bias walk, noise, scale error and 1° quantisation of
:func:`lego_slam.sim.robot.simulate_gyro`, reported clockwise-positive like
the EV3 sensor.  Time is the server's clock (real time), so a laptop program
cannot tell it from the robot.

A zero set-point ramps down like any other; ``stop()`` (the brick's safety
stops: watchdog, link lost, program end) brakes: the ramp limits are
multiplied by ``brake_factor`` (the EV3's ``brake`` stop action halts a wheel
within a few hundredths of a second).

:class:`SimBrick` runs the server in a background thread::

    with SimBrick(seed=1) as brick:          # listening on 127.0.0.1:brick.port
        ...                                  # EV3Client("127.0.0.1", brick.port, token=brick.token)
    brick.hardware.drive_log()               # the true motion (DriveLog)
"""

from __future__ import annotations

import threading
import time

import numpy as np

from ..sim.params import RobotParams
from ..sim.robot import DriveLog
from . import auth
from .brick_server import BrickServer

DEG = np.pi / 180.0


class SimulatedEV3:
    """The kit's simulated robot as brick hardware (ticks, ticks/s, degrees clockwise).

    Parameters
    ----------
    robot : RobotParams
        Nominal geometry, true errors, slip, ramps, gyro.
    rng : numpy.random.Generator
        Slip and gyro noise.
    start : (3,) float
        True start pose ``[x, y, yaw]`` in ``map``.
    dt : float
        Physics step, seconds (as ``simulate_drive``).
    brake_factor : float
        Deceleration of ``stop()`` relative to the ramps.
    """

    def __init__(
        self,
        robot: RobotParams | None = None,
        rng: np.random.Generator | None = None,
        *,
        start=(0.0, 0.0, 0.0),
        dt: float = 0.002,
        brake_factor: float = 4.0,
    ) -> None:
        self.robot = robot or RobotParams()
        rng = rng if rng is not None else np.random.default_rng(0)
        self._rng_slip, self._rng_gyro = rng.spawn(2)
        self.dt = float(dt)
        self.brake_factor = float(brake_factor)
        r = self.robot
        self._r_true = np.array([r.true_wheel_radius_left, r.true_wheel_radius_right])
        self._a = np.exp(-self.dt / r.slip_tau)
        self._slip = self._rng_slip.normal(0.0, r.slip_std, size=2)
        self.pose = np.asarray(start, dtype=float).copy()
        self.phi = np.zeros(2)
        self.v = self.w = 0.0
        self.cmd = (0.0, 0.0)
        self.braking = False
        self.t0: float | None = None
        self.n = 0
        self._log: list[tuple] = []
        self.reads: list[tuple[float, int]] = []  # (time, physics step whose state was read)
        self._gyro_t: float | None = None
        self._gyro_yaw = 0.0
        self._gyro_internal = 0.0
        self._gyro_bias = r.gyro.bias_deg_s * DEG
        self.lock = threading.Lock()

    # -- physics -------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Time of the current physics state (server clock)."""
        return (self.t0 or 0.0) + self.n * self.dt

    def advance(self, t: float) -> None:
        """Step the physics up to time ``t`` (server clock) with the set-point in force."""
        with self.lock:
            self._advance(t)

    def _advance(self, t: float) -> None:
        if self.t0 is None:
            self.t0 = t
        r = self.robot
        b_nom, r_nom = r.track_width, r.wheel_radius
        k = self.brake_factor if self.braking else 1.0
        dv, dw = r.accel * self.dt * k, r.turn_accel * self.dt * k
        while self.t < t:
            v_cmd, w_cmd = self.cmd
            self._log.append((self.n * self.dt, *self.pose, *self.phi, v_cmd, w_cmd))
            self.v += float(np.clip(v_cmd - self.v, -dv, dv))
            self.w += float(np.clip(w_cmd - self.w, -dw, dw))
            omega = np.array([(self.v - self.w * b_nom / 2) / r_nom, (self.v + self.w * b_nom / 2) / r_nom])
            self._slip = self._a * self._slip + self._rng_slip.normal(
                0.0, r.slip_std * np.sqrt(1 - self._a**2), size=2
            )
            ground = self._r_true * omega * (1.0 + self._slip)
            vt, wt = (ground[0] + ground[1]) / 2, (ground[1] - ground[0]) / r.true_track_width
            mid = self.pose[2] + 0.5 * wt * self.dt
            self.pose = self.pose + np.array(
                [vt * self.dt * np.cos(mid), vt * self.dt * np.sin(mid), wt * self.dt]
            )
            self.phi = self.phi + omega * self.dt
            self.n += 1

    def wheel_speeds(self) -> np.ndarray:
        """``(2,)`` current left/right wheel speeds, rad/s."""
        r = self.robot
        b, rad = r.track_width, r.wheel_radius
        return np.array([(self.v - self.w * b / 2) / rad, (self.v + self.w * b / 2) / rad])

    # -- the hardware interface of BrickServer --------------------------------------
    def drive(self, left: float, right: float, t: float | None = None) -> None:
        """Set-points in ticks (degrees) per second, applied from the server's current time."""
        with self.lock:
            if t is not None:
                self._advance(t)
            r = self.robot
            wl, wr = left * DEG, right * DEG
            self.cmd = (r.wheel_radius * (wl + wr) / 2, r.wheel_radius * (wr - wl) / r.track_width)
            self.braking = False

    def stop(self) -> None:
        with self.lock:
            self.cmd = (0.0, 0.0)
            self.braking = True

    def read(self, t: float) -> tuple:
        """``(left, right, left_speed, right_speed, gyro_angle, gyro_rate, flags)`` at time ``t``."""
        with self.lock:
            self._advance(t)
            tick = 2 * np.pi / self.robot.ticks_per_rev
            ticks = np.floor(self.phi / tick + 1e-9).astype(int)
            speeds = np.round(self.wheel_speeds() / tick)
            angle, rate = self._gyro(t)
            self.reads.append((t, self.n))
            return int(ticks[0]), int(ticks[1]), float(speeds[0]), float(speeds[1]), angle, rate, 0

    def _gyro(self, t: float) -> tuple[int, int]:
        g = self.robot.gyro
        yaw = float(self.pose[2])
        dt = 1.0 / g.rate_hz if self._gyro_t is None else max(t - self._gyro_t, 1e-6)
        true_rate = 0.0 if self._gyro_t is None else (yaw - self._gyro_yaw) / dt
        self._gyro_bias += self._rng_gyro.normal(0.0, g.bias_walk_deg_s_sqrt_s * DEG) * np.sqrt(dt)
        noise = self._rng_gyro.normal(0.0, g.noise_deg_s * DEG)
        measured = (1.0 + g.scale_error) * true_rate + self._gyro_bias + noise
        if self._gyro_t is not None:
            self._gyro_internal += measured * dt
        self._gyro_t, self._gyro_yaw = t, yaw
        q_rate, q_angle = g.rate_resolution_deg_s, g.angle_resolution_deg
        angle_deg = np.round(np.degrees(self._gyro_internal) / q_angle) * q_angle
        rate_deg = np.round(np.degrees(measured) / q_rate) * q_rate
        return -int(round(angle_deg)), -int(round(rate_deg))  # the EV3 counts clockwise

    def close(self) -> None:
        self.stop()

    # -- what happened ---------------------------------------------------------------
    def drive_log(self) -> DriveLog:
        """The true motion so far as a :class:`~lego_slam.sim.robot.DriveLog` (``t`` from the first step)."""
        with self.lock:
            a = np.array(self._log, dtype=float).reshape(-1, 8)
        speeds = np.zeros((len(a), 2))
        if len(a) > 1:
            speeds[:-1] = np.diff(a[:, 4:6], axis=0) / self.dt
        return DriveLog(a[:, 0], a[:, 1:4], a[:, 4:6], speeds, a[:, 6:8])


class SimBrick:
    """A :class:`BrickServer` over :class:`SimulatedEV3` on ``127.0.0.1``, served by a thread.

    Parameters
    ----------
    robot : RobotParams or None
    seed : int
        Seeds the slip and the gyro.
    host : str
        Address to listen on (the default keeps it on this machine).
    port : int
        0 picks a free port (see :attr:`port`).
    start : (3,) float
        True start pose in ``map``.
    token : bytes or None
        The shared token a laptop must prove it holds (None: a fresh random one, see :attr:`token`).
    **server_kw
        Passed to :class:`BrickServer` (``rate``, ``watchdog_s``, ``max_wheel_speed``, ...).

    Attributes
    ----------
    token : bytes
    hardware : SimulatedEV3
    server : BrickServer
    states : list of tuple
        Every STATE sent: ``(seq, t, left, right, left_speed, right_speed, angle, rate, flags)``.
    """

    def __init__(
        self,
        robot: RobotParams | None = None,
        *,
        seed: int = 0,
        host: str = "127.0.0.1",
        port: int = 0,
        start=(0.0, 0.0, 0.0),
        token: bytes | None = None,
        **server_kw,
    ) -> None:
        robot = robot or RobotParams()
        self.token = bytes(token) if token is not None else auth.random_bytes(32).hex().encode()
        self.hardware = SimulatedEV3(robot, np.random.default_rng(seed), start=start)
        self.states: list[tuple] = []
        geometry = {
            "wheel_radius": robot.wheel_radius,
            "track_width": robot.track_width,
            "ticks_per_rev": robot.ticks_per_rev,
        }
        server_kw.setdefault("name", "sim-ev3")
        self.server = BrickServer(
            _TimedHardware(self.hardware, time.monotonic), geometry, host, port,
            on_state=self.states.append, token=self.token, **server_kw,
        )  # fmt: skip
        self.port = self.server.port
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def start(self) -> SimBrick:
        self._thread = threading.Thread(target=self._serve, name="sim-brick", daemon=True)
        self._thread.start()
        return self

    def _serve(self) -> None:
        try:
            self.server.serve(self._stop.is_set)
        except BaseException as exc:  # surfaced by stop()
            self.error = exc

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread and close the server (motors stopped, BYE sent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError("simulated brick thread did not stop")
        self.server.close()
        if self.error is not None:
            raise self.error

    def __enter__(self) -> SimBrick:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class _TimedHardware:
    """Passes the server's clock to :meth:`SimulatedEV3.drive` so commands start at the right step."""

    def __init__(self, hw: SimulatedEV3, clock) -> None:
        self.hw, self.clock = hw, clock

    def read(self, t: float) -> tuple:
        return self.hw.read(t)

    def drive(self, left: float, right: float) -> None:
        self.hw.drive(left, right, self.clock())

    def stop(self) -> None:
        self.hw.advance(self.clock())  # physics up to now with the old set-point
        self.hw.stop()

    def close(self) -> None:
        self.hw.close()
