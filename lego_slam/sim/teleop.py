"""A person driving the robot with ``teleop_twist_keyboard``: straight runs, stops, turns in place.

The driver is a small state machine that watches the *true* robot (as a
person watches the real one) and presses keys: turn on the spot towards the
next waypoint, let go a little early so the robot stops near the heading,
tap again if it is off by more than a few degrees, drive straight with small
arc corrections, stop, wait a moment, go on.  Commands change only at the
person's reaction rate and take the keyboard's fixed speeds.

Plans are lists of actions:

- ``("pause", seconds)``
- ``("goto", (x, y))`` — face the point, then drive to it
- ``("turn_to", yaw)`` — turn on the spot to an absolute heading (radians, ``map``)
- ``("spin", angle)`` — turn on the spot by ``angle`` radians (sign = direction)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import WorldError
from ..core.geometry import wrap_angle
from .params import RobotParams


@dataclass(frozen=True)
class TeleopConfig:
    """How the person drives (the driver's settings; the robot's own limits are :class:`RobotParams`).

    Attributes
    ----------
    speed, turn_rate : float
        Keyboard speeds (m/s, rad/s).
    slow_turn_rate : float
        Speed of the corrective taps, rad/s.
    heading_tolerance_deg : float
        Heading error the person accepts before driving off.
    reaction : float
        Seconds between two decisions (key presses).
    arc_rate : float
        Turn rate of the arc keys used to correct the heading while driving, rad/s.
    pause : (2,) float
        Range of the random stop between two legs, seconds.
    accel, turn_accel : float
        The robot's ramps, m/s² and rad/s² (to let go of a key early enough).
    """

    speed: float = 0.15
    turn_rate: float = 0.8
    slow_turn_rate: float = 0.25
    heading_tolerance_deg: float = 3.0
    reaction: float = 0.1
    arc_rate: float = 0.25
    pause: tuple[float, float] = (0.6, 1.6)
    accel: float = 0.4
    turn_accel: float = 2.0

    @classmethod
    def from_robot(cls, robot: RobotParams, **kw) -> TeleopConfig:
        base = {
            "speed": robot.max_speed,
            "turn_rate": robot.max_turn_rate,
            "accel": robot.accel,
            "turn_accel": robot.turn_accel,
        }
        return cls(**(base | kw))


class TeleopDriver:
    """Callable controller ``(t, true_pose) -> (v, w, finished)`` for :func:`~lego_slam.sim.robot.simulate_drive`.

    Parameters
    ----------
    plan : list of tuples
        Actions (module docstring); the random parts (pause lengths) are in the plan.
    config : TeleopConfig
    """

    def __init__(self, plan: list[tuple], config: TeleopConfig) -> None:
        self.plan = list(plan)
        self.p = config
        self.i = 0  # current action
        self.phase = ""  # state within the action ("" = not started)
        self.t_next = 0.0  # next decision
        self.cmd = (0.0, 0.0)
        self.until = 0.0  # end of a pause or of the wait after a coarse turn
        self.spin_left = 0.0
        self.last_yaw = 0.0
        self.leg_start = np.zeros(2)

    @property
    def finished(self) -> bool:
        return self.i >= len(self.plan)

    def __call__(self, t: float, pose: np.ndarray) -> tuple[float, float, bool]:
        if t + 1e-12 >= self.t_next:  # the person only reacts every `reaction` seconds
            self.t_next = t + self.p.reaction
            self.cmd = self._decide(t, pose)
        return self.cmd[0], self.cmd[1], self.finished

    def _next(self) -> None:
        self.i += 1
        self.phase = ""

    def _decide(self, t: float, pose: np.ndarray) -> tuple[float, float]:
        handlers = {
            "pause": self._pause,
            "turn_to": self._turn,
            "goto_face": self._turn,
            "drive": self._drive,
            "spin": self._spin,
        }
        while not self.finished:
            kind, arg = self.plan[self.i]
            if kind == "goto":  # face the point, wait a moment, drive to it
                goal = np.asarray(arg, dtype=float)
                self.plan[self.i : self.i + 1] = [("goto_face", goal), ("pause", 0.4), ("drive", goal)]
                continue
            if kind not in handlers:
                raise WorldError(f"teleop plan: unknown action {kind!r}")
            key = handlers[kind](t, pose, kind, arg)
            if key is not None:
                return key
            self._next()
        return 0.0, 0.0

    # each handler returns the key to hold, or None when its action is done
    def _pause(self, t, pose, kind, arg) -> tuple[float, float] | None:
        if self.phase != "pause":
            self.phase, self.until = "pause", t + float(arg)
        return (0.0, 0.0) if t < self.until else None

    def _stop_distance(self, rate: float, accel: float) -> float:
        """How far the robot goes after the key is released (ramp down + half a reaction)."""
        return rate**2 / (2 * accel) + rate * self.p.reaction / 2

    def _turn(self, t, pose, kind, arg) -> tuple[float, float] | None:
        p = self.p
        if kind == "turn_to":
            target = float(arg)
        else:
            target = float(np.arctan2(arg[1] - pose[1], arg[0] - pose[0]))
        err = float(wrap_angle(target - pose[2]))
        tol = np.radians(p.heading_tolerance_deg)
        if self.phase == "":
            if abs(err) <= tol:
                return None
            self.phase = "coarse" if abs(err) > np.radians(20) else "fine"
        if self.phase == "coarse":
            if abs(err) > self._stop_distance(p.turn_rate, p.turn_accel):
                return 0.0, float(np.sign(err)) * p.turn_rate
            # let go, wait until the robot is still, then look again
            self.phase, self.until = "settle", t + p.reaction + p.turn_rate / p.turn_accel + 0.3
        if self.phase == "settle":
            if t < self.until:
                return 0.0, 0.0
            self.phase = "fine"
        if abs(err) > max(tol, self._stop_distance(p.slow_turn_rate, p.turn_accel)):
            return 0.0, float(np.sign(err)) * p.slow_turn_rate
        return None

    def _drive(self, t, pose, kind, arg) -> tuple[float, float] | None:
        p = self.p
        goal = np.asarray(arg, dtype=float)
        if self.phase == "":
            self.phase, self.leg_start = "drive", pose[:2].copy()
        d = goal - self.leg_start
        u = d / max(float(np.linalg.norm(d)), 1e-9)
        remaining = float(np.dot(goal - pose[:2], u))
        if remaining <= self._stop_distance(p.speed, p.accel):
            return None
        bearing = float(np.arctan2(goal[1] - pose[1], goal[0] - pose[0]))
        err = float(wrap_angle(bearing - pose[2]))
        w = 0.0
        if abs(err) > np.radians(2.0) and remaining > 0.15:  # tap an arc key
            w = float(np.sign(err)) * p.arc_rate
        return p.speed, w

    def _spin(self, t, pose, kind, arg) -> tuple[float, float] | None:
        p = self.p
        angle = float(arg)
        if self.phase == "":
            self.phase, self.spin_left, self.last_yaw = "spin", angle, float(pose[2])
        self.spin_left -= float(pose[2]) - self.last_yaw
        self.last_yaw = float(pose[2])
        rate = p.slow_turn_rate if abs(angle) < 1.0 else min(p.turn_rate, 0.45)
        if self.spin_left * np.sign(angle) > self._stop_distance(rate, p.turn_accel):
            return 0.0, float(np.sign(angle)) * rate
        return None


def loop_plan(
    route: np.ndarray, start_yaw: float, rng: np.random.Generator, config: TeleopConfig
) -> list[tuple]:
    """Drive through ``route`` (``(K, 2)``, starting where the robot stands) and face ``start_yaw`` again."""
    plan: list[tuple] = [("pause", 2.0)]
    for point in np.asarray(route, dtype=float)[1:]:
        plan.append(("goto", point))
        plan.append(("pause", float(rng.uniform(*config.pause))))
    plan += [("turn_to", float(start_yaw)), ("pause", 2.0)]
    return plan


def spin_plan(turns_deg: float = 380.0) -> list[tuple]:
    """Stand still, turn on the spot by ``turns_deg`` (counter-clockwise), stand still."""
    return [("pause", 2.0), ("spin", np.radians(turns_deg)), ("pause", 2.0)]
