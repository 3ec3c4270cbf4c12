"""Exercises of notebook 01 (the dataset): scans to points, composing poses, poses between stamps."""

from __future__ import annotations

import numpy as np

from ..core import geometry as geo
from .exercise import Exercise


# --------------------------------------------------------------------------- 01.2 polar → Cartesian
def _scan_case():
    rng = np.random.default_rng(1)
    angles = np.linspace(-2.09, 2.09, 681)
    ranges = rng.uniform(0.2, 5.0, 681)
    ranges[rng.choice(681, 60, replace=False)] = np.inf  # no return
    return ranges, angles


def solution_scan_to_points(ranges, angles):
    ok = np.isfinite(ranges)
    return np.column_stack([ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])])


def check_scan_to_points(fn):
    ranges, angles = _scan_case()
    got = np.asarray(fn(ranges.copy(), angles.copy()), dtype=float)
    want = solution_scan_to_points(ranges, angles)
    if got.ndim != 2 or got.shape[1] != 2:
        return False, f"return an (N, 2) array of x, y; yours has shape {got.shape}."
    if len(got) != len(want):
        return False, (
            f"{len(got)} points for {np.isfinite(ranges).sum()} beams with a return: "
            "beams without a return (inf) must be left out."
        )
    if np.allclose(got, want[:, ::-1], atol=1e-9) and not np.allclose(got, want, atol=1e-9):
        return False, "x and y are swapped: which axis does angle 0 point along?"
    if not np.allclose(got, want, atol=1e-9):
        return False, "the points are off: a beam at angle a and range r ends at r·(cos a, sin a)."
    return True, "the laser frame's points, beams without a return dropped."


def _wrong_scan_keeps_inf(ranges, angles):
    return np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)])


def _wrong_scan_swapped(ranges, angles):
    ok = np.isfinite(ranges)
    return np.column_stack([ranges[ok] * np.sin(angles[ok]), ranges[ok] * np.cos(angles[ok])])


# --------------------------------------------------------------------------- 01.3 compose
def solution_compose(a, b):
    x, y, th = a
    c, s = np.cos(th), np.sin(th)
    return np.array([x + c * b[0] - s * b[1], y + s * b[0] + c * b[1], geo.wrap_angle(th + b[2])])


def check_compose(fn):
    rng = np.random.default_rng(2)
    for _ in range(20):
        a = rng.uniform([-3, -3, -np.pi], [3, 3, np.pi])
        b = rng.uniform([-3, -3, -np.pi], [3, 3, np.pi])
        got = np.asarray(fn(a.copy(), b.copy()), dtype=float).reshape(3)
        want = geo.compose(a, b)
        if np.allclose(got[:2], a[:2] + b[:2]):
            return (
                False,
                "adding the poses ignores that b is given in a's frame: rotate b's x, y by a's yaw first.",
            )
        if not np.allclose(got[:2], want[:2], atol=1e-9):
            return (
                False,
                "the position is off: b's (x, y) must be rotated by a's yaw, then added to a's (x, y).",
            )
        if abs(geo.wrap_angle(got[2] - want[2])) > 1e-9:
            return False, "the position is right, the heading is not: how do two turns add up?"
        if not -np.pi <= got[2] <= np.pi:
            return False, "right pose, but keep the yaw in [-π, π] (geometry.wrap_angle)."
    return True, "a ⊕ b: b seen from a, expressed in a's parent frame."


def _wrong_compose_added(a, b):
    return np.asarray(a) + np.asarray(b)


def _wrong_compose_unrotated_heading(a, b):
    x, y, th = a
    c, s = np.cos(th), np.sin(th)
    return np.array([x + c * b[0] - s * b[1], y + s * b[0] + c * b[1], b[2]])


# --------------------------------------------------------------------------- 01.1 pose at a time
def _odom_case():
    t = np.arange(0.0, 10.0, 1 / 30)
    yaw = geo.wrap_angle(0.9 * t)  # turning: crosses ±π several times
    poses = np.column_stack([np.cos(t), np.sin(t), yaw])
    query = np.linspace(0.05, 9.9, 2001)
    return t, poses, query


def solution_pose_at(stamps, poses, t):
    yaw = np.unwrap(poses[:, 2])
    out = np.column_stack([np.interp(t, stamps, poses[:, k]) for k in (0, 1)] + [np.interp(t, stamps, yaw)])
    out[:, 2] = geo.wrap_angle(out[:, 2])
    return out


def check_pose_at(fn):
    stamps, poses, query = _odom_case()
    got = np.asarray(fn(stamps.copy(), poses.copy(), query.copy()), dtype=float)
    want = solution_pose_at(stamps, poses, query)
    if got.shape != want.shape:
        return False, f"return one pose [x, y, yaw] per query time: shape {want.shape}, yours {got.shape}."
    if not np.allclose(got[:, :2], want[:, :2], atol=1e-9):
        return (
            False,
            "x and y are off: interpolate each linearly between the two samples around t (np.interp).",
        )
    dyaw = np.abs(geo.wrap_angle(got[:, 2] - want[:, 2]))
    if dyaw.max() > 1e-6:
        bad = int(np.sum(dyaw > 1e-6))
        return False, (
            f"{bad} headings are wrong — look at the samples where yaw jumps from +π to −π: "
            "what does a straight-line interpolation do there?"
        )
    return True, "the robot's pose at any time from its samples, yaw unwrapped first."


def _wrong_pose_at_wrapped(stamps, poses, t):
    return np.column_stack([np.interp(t, stamps, poses[:, k]) for k in range(3)])


EXERCISES = [
    Exercise(
        "01.2",
        "a scan's points in the laser frame",
        "implement",
        check_scan_to_points,
        solution_scan_to_points,
        (_wrong_scan_keeps_inf, _wrong_scan_swapped),
    ),
    Exercise(
        "01.3",
        "composing two poses",
        "implement",
        check_compose,
        solution_compose,
        (_wrong_compose_added, _wrong_compose_unrotated_heading),
    ),
    Exercise(
        "01.1",
        "the pose between two odometry samples",
        "implement",
        check_pose_at,
        solution_pose_at,
        (_wrong_pose_at_wrapped,),
    ),
]
