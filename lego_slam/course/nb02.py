"""Exercises of notebook 02 (wheel odometry): the exact arc step, a heading bug, the banana's shape.

* 02.1 — implement one exact-arc step of a differential drive (checked against
  :func:`lego_slam.odometry.local_increments`);
* 02.2 — find the bug in a midpoint step (:func:`odometry_step_with_a_bug`) and fix it
  (checked against :func:`lego_slam.odometry.integrate` with ``method="midpoint"``);
* 02.3 — predict what doubling the rotation noise does to the particle cloud of the
  odometry motion model (the truth is computed with
  :func:`lego_slam.odometry.propagate_particles`).

Wheel travel ``d_left``, ``d_right`` and the track width are in metres; poses are
``[x, y, yaw]`` (metres, radians), x forward, y left, yaw counter-clockwise.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..core import geometry as geo
from ..odometry import DiffDriveParams, body_increments, integrate, local_increments, propagate_particles
from .exercise import Exercise, letter, letter_hint


# --------------------------------------------------------------------------- 02.1 the exact arc step
def _arc_cases() -> np.ndarray:
    """``(K, 3)`` rows ``[d_left, d_right, track]`` (metres): turns both ways, straight, on the spot."""
    rng = np.random.default_rng(21)
    track = 0.125
    random = np.column_stack([rng.uniform(-0.05, 0.1, 30), rng.uniform(-0.05, 0.1, 30), np.full(30, track)])
    straight = np.array(
        [
            [0.05, 0.05, track],  # straight ahead: dθ = 0
            [-0.03, -0.03, track],  # straight backwards
            [-0.02, 0.02, track],  # on the spot, counter-clockwise
        ]
    )
    edges = np.array(
        [
            [0.04, 0.04 + 1e-7, track],  # almost straight
            [0.0, 0.2, track],  # pivot about the left wheel, a big turn
        ]
    )
    return np.vstack([straight, random, edges])


def _kit_arc_step(d_left: float, d_right: float, track: float) -> np.ndarray:
    """The kit's exact arc step ``[dx, dy, dθ]`` for wheel travel in metres (unit-radius wheels)."""
    params = DiffDriveParams(wheel_radius_left=1.0, wheel_radius_right=1.0, track_width=track)
    ds, dth = body_increments(np.array([[d_left, d_right]]), params)
    return local_increments(ds, dth, "exact")[0]


def solution_arc_step(d_left, d_right, track):
    ds = (d_right + d_left) / 2
    dtheta = (d_right - d_left) / track
    if abs(dtheta) < 1e-6:  # (nearly) straight: the limits of sin(x)/x and (1 - cos x)/x
        return np.array([ds * (1 - dtheta**2 / 6), ds * dtheta / 2, dtheta])
    radius = ds / dtheta
    return np.array([radius * np.sin(dtheta), radius * (1 - np.cos(dtheta)), dtheta])


def check_arc_step(fn):
    for d_left, d_right, track in _arc_cases():
        case = f"d_left = {d_left:.4g} m, d_right = {d_right:.4g} m"
        try:
            got = np.asarray(fn(float(d_left), float(d_right), float(track)), dtype=float).reshape(-1)
        except (ZeroDivisionError, FloatingPointError):
            return False, (
                f"for {case} your code divides by zero: the robot drives straight there. "
                "What do your formulas tend to as dθ → 0?"
            )
        want = _kit_arc_step(d_left, d_right, track)
        if got.shape != (3,):
            return False, f"return one step [dx, dy, dθ]; for {case} yours has {got.size} numbers."
        if not np.all(np.isfinite(got)):
            return False, (
                f"for {case} your step is not a number (nan or inf): the robot drives straight there. "
                "What do your formulas tend to as dθ → 0?"
            )
        if abs(got[2] - want[2]) > 1e-9:
            if abs(got[2] + want[2]) < 1e-9:
                return False, "the robot turns the wrong way: which wheel rolls farther in a left turn?"
            return (
                False,
                f"dθ is off for {case}: how does the difference of the wheels' travel turn the robot?",
            )
        if np.allclose(got[:2], [(d_left + d_right) / 2, 0.0], atol=1e-9) and abs(want[1]) > 1e-6:
            return False, (
                "in a turn your step still goes straight along the old heading (dy = 0): that is Euler's "
                "shortcut, not the arc."
            )
        if not np.allclose(got[:2], want[:2], rtol=1e-7, atol=1e-9):
            direction = np.arctan2(got[1], got[0]) - np.arctan2(want[1], want[0])
            if abs(geo.wrap_angle(direction)) < 1e-7 and abs(np.hypot(*got[:2]) - np.hypot(*want[:2])) > 1e-9:
                return False, (
                    f"for {case} the step points the right way but has the wrong length: is the "
                    "straight line from start to end (the chord) as long as the arc?"
                )
            return False, (
                f"dx, dy are off for {case}: draw the arc (radius ds/dθ) and read off where it ends, "
                "in the frame of the pose before the step."
            )
    return True, "the arc step, straight lines and turns on the spot included."


def _wrong_arc_euler(d_left, d_right, track):
    return np.array([(d_left + d_right) / 2, 0.0, (d_right - d_left) / track])


def _wrong_arc_midpoint(d_left, d_right, track):
    ds, dth = (d_left + d_right) / 2, (d_right - d_left) / track
    return np.array([ds * np.cos(dth / 2), ds * np.sin(dth / 2), dth])


def _wrong_arc_no_straight_case(d_left, d_right, track):
    ds, dth = (d_left + d_right) / 2, (d_right - d_left) / track
    return np.array([ds / dth * np.sin(dth), ds / dth * (1 - np.cos(dth)), dth])


def _wrong_arc_turns_right(d_left, d_right, track):
    return solution_arc_step(d_right, d_left, track)


# --------------------------------------------------------------------------- 02.2 the heading of a midpoint step
def odometry_step_with_a_bug(pose, d_left, d_right, track):
    """One midpoint step of wheel odometry, meant to move along the mean heading θ + dθ/2 (it has a bug)."""
    x, y, theta = pose
    ds = (d_right + d_left) / 2
    dtheta = (d_right - d_left) / track
    theta = theta + dtheta
    x = x + ds * np.cos(theta)
    y = y + ds * np.sin(theta)
    return np.array([x, y, theta])


def solution_odometry_step(pose, d_left, d_right, track):
    x, y, theta = pose
    ds = (d_right + d_left) / 2
    dtheta = (d_right - d_left) / track
    x = x + ds * np.cos(theta + dtheta / 2)
    y = y + ds * np.sin(theta + dtheta / 2)
    theta = theta + dtheta
    return np.array([x, y, theta])


def _drive() -> np.ndarray:
    """``(K, 2)`` wheel travel ``[d_left, d_right]`` in metres: a slow 2 Hz drive with left and right turns."""
    rng = np.random.default_rng(22)
    k = np.arange(60)
    forward = 0.05 + 0.01 * rng.standard_normal(60)
    turn = 0.012 * np.sin(k / 9.0)  # half the wheels' difference, metres
    return np.column_stack([forward - turn, forward + turn])


def _chain(step, travel: np.ndarray, track: float) -> np.ndarray:
    pose = np.array([0.5, -0.2, 0.3])
    out = [pose]
    for d_left, d_right in travel:
        pose = np.asarray(step(pose.copy(), float(d_left), float(d_right), track), dtype=float).reshape(-1)
        if pose.shape != (3,):
            raise ValueError(f"a step must return [x, y, θ], got {pose.size} numbers")
        out.append(pose)
    return np.array(out)


def check_odometry_step(fn):
    travel, track = _drive(), 0.125
    params = DiffDriveParams(wheel_radius_left=1.0, wheel_radius_right=1.0, track_width=track)
    ds, dth = body_increments(travel, params)
    want = integrate(ds, dth, pose0=np.array([0.5, -0.2, 0.3]), method="midpoint")
    got = _chain(fn, travel, track)
    if np.max(np.abs(geo.wrap_angle(got[:, 2] - want[:, 2]))) > 1e-9:
        return False, "the heading is off: each step turns the robot by (d_right − d_left)/track."
    off = np.linalg.norm(got[:, :2] - want[:, :2], axis=1)
    if off.max() <= 1e-9:
        return True, "the chord follows the mean heading of the step."
    euler = integrate(ds, dth, pose0=np.array([0.5, -0.2, 0.3]), method="euler")
    if np.allclose(got[:, :2], euler[:, :2], atol=1e-9):
        return False, (
            "your steps follow the heading from *before* each turn: that is the Euler step (first order). "
            "The midpoint rule points each chord along another heading."
        )
    return False, (
        f"the headings agree, the positions do not: {1000 * off.max():.1f} mm off after {len(travel)} steps "
        "at 2 Hz. Along which heading does your chord point — before, during or after the turn?"
    )


def _wrong_step_euler(pose, d_left, d_right, track):
    x, y, theta = pose
    ds, dtheta = (d_right + d_left) / 2, (d_right - d_left) / track
    return np.array([x + ds * np.cos(theta), y + ds * np.sin(theta), theta + dtheta])


def _wrong_step_half_turn(pose, d_left, d_right, track):
    x, y, theta = pose
    ds, dtheta = (d_right + d_left) / 2, (d_right - d_left) / track
    theta = theta + dtheta / 2
    return np.array([x + ds * np.cos(theta), y + ds * np.sin(theta), theta])


# --------------------------------------------------------------------------- 02.3 the banana's shape
#: noise of the motion model's cloud in notebook 02, (α1, α2, α3, α4)
BANANA_ALPHAS = (0.02, 0.02, 0.01, 0.01)
#: the same with the two rotation alphas (α1, α2) doubled
DOUBLED_ROTATION_ALPHAS = (0.04, 0.04, 0.01, 0.01)

BANANA_CHOICES = {
    "A": "longer along the path",
    "B": "wider across the path, a stronger bend",
    "C": "bigger by the same factor in every direction",
    "D": "about the same",
}


def straight_drive(length: float = 3.0, steps: int = 30) -> np.ndarray:
    """``(steps + 1, 3)`` odometry poses of a straight drive along x (metres, radians)."""
    return np.column_stack([np.linspace(0.0, length, steps + 1), np.zeros(steps + 1), np.zeros(steps + 1)])


def banana_spread(alphas, seed: int = 0) -> tuple[float, float]:
    """Spread of the final particle cloud of :func:`straight_drive`: std along and across the path, metres."""
    cloud = propagate_particles(straight_drive(), alphas, np.random.default_rng(seed), 500)[-1]
    return float(cloud[:, 0].std()), float(cloud[:, 1].std())


@lru_cache(maxsize=1)
def _banana_truth() -> str:
    along0, across0 = banana_spread(BANANA_ALPHAS)
    along1, across1 = banana_spread(DOUBLED_ROTATION_ALPHAS)
    grow_along, grow_across = along1 / along0, across1 / across0
    if max(grow_along, grow_across) < 1.1:
        return "D"
    if abs(grow_along - grow_across) < 0.1:
        return "C"
    return "A" if grow_along > grow_across else "B"


def check_banana(answer):
    choice = letter(answer, BANANA_CHOICES)
    if choice is None:
        return False, letter_hint(BANANA_CHOICES, answer)
    if choice == _banana_truth():
        return True, (
            "rotation noise turns into sideways error that grows with the distance driven; "
            "how far the robot went depends on the translation noise."
        )
    hints = {
        "A": "how far the robot drove is set by the translation noise (α3, α4), which did not change.",
        "C": (
            "the alphas you doubled feed the two rotations of each step, not its translation: "
            "which way does a small rotation error move the end point?"
        ),
        "D": "doubling a variance multiplies its standard deviation by √2: something must change.",
        "B": "compare the two spreads in the cell below: which one grew?",
    }
    return False, hints[choice] + " Run the cell below and compare the two clouds."


EXERCISES = [
    Exercise(
        "02.1",
        "the exact arc step",
        "implement",
        check_arc_step,
        solution_arc_step,
        (_wrong_arc_euler, _wrong_arc_midpoint, _wrong_arc_no_straight_case, _wrong_arc_turns_right),
    ),
    Exercise(
        "02.2",
        "a midpoint step that drifts",
        "find the bug",
        check_odometry_step,
        solution_odometry_step,
        (odometry_step_with_a_bug, _wrong_step_euler, _wrong_step_half_turn),
    ),
    Exercise(
        "02.3",
        "twice the rotation noise",
        "predict",
        check_banana,
        "B",
        ("A", "C", "D", "E"),
    ),
]
