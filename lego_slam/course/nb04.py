"""Exercises of notebook 04 (ICP on recorded scans): a far initial guess, gated matching, the day-3 swap.

* 04.1 — predict what a 30° error in the initial guess does to ICP on the notebook's scan
  pair (the truth is computed with :func:`lego_slam.icp.icp`);
* 04.2 — implement nearest-neighbour matching with a distance gate (checked against
  :class:`scipy.spatial.cKDTree` on a recorded scan pair);
* 04.3 — find the bug in a scan-to-scan lidar odometry (:func:`lidar_odometry_with_a_bug`)
  and fix it (checked against the true path of a drive through the synthetic room).

Points are rows of ``(N, 2)`` arrays in metres; ``src`` is the new scan Sₙ, ``dst``
the previous one Sₙ₋₁; a pose ``[dx, dy, yaw]`` of ``src`` in ``dst``'s frame moves
``src`` onto ``dst``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from ..core import data
from ..core import geometry as geo
from ..icp import ICPConfig, ICPTarget, icp
from ..icp.scan import scan_points
from ..icp.synthetic import room_scan
from ..io import open_recording
from .exercise import Exercise, letter, letter_hint


@lru_cache(maxsize=1)
def recorded_pair(gap: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scan pair of notebook 04: ``src``, ``dst`` (``base_link`` points, metres) and the true motion.

    ``dst`` is scan ``k − gap`` and ``src`` scan ``k`` of the bundled ``room_loop`` recording, ``k`` the
    end of its fastest forward stretch of ``gap`` scans; the motion ``[dx, dy, yaw]`` is the ground truth's.
    """
    rec = open_recording(data.path("bags/room_loop"))
    scans = rec.scan()
    mount = rec.tf.lookup("base_link", scans.frame_id)
    gt = rec.ground_truth
    gt_at = gt.interpolate(np.clip(scans.stamps, gt.stamps[0], gt.stamps[-1])).se2
    forward = geo.relative(gt_at[:-gap], gt_at[gap:])[:, 0]
    k = int(np.argmax(forward)) + gap
    dst, src = scan_points(scans, k - gap, mount=mount), scan_points(scans, k, mount=mount)
    return src, dst, geo.relative(gt_at[k - gap], gt_at[k])


# --------------------------------------------------------------------------- 04.1 a far initial guess
#: the error of the initial guess in exercise 04.1, degrees
GUESS_ERROR_DEG = 30.0

GUESS_CHOICES = {
    "A": "the same pose, in about as many iterations (at most 3 more)",
    "B": "the same pose, after clearly more iterations",
    "C": "a different, wrong pose",
}


def icp_from_turned_guess(degrees: float):
    """Point-to-line ICP of :func:`recorded_pair` started from the guess ``[0, 0, degrees]`` (an :class:`ICPResult`)."""
    src, dst, _ = recorded_pair()
    return icp(src, ICPTarget(dst, ordered=True), init=[0.0, 0.0, np.deg2rad(degrees)], config=ICPConfig())


@lru_cache(maxsize=1)
def _guess_truth() -> str:
    base, turned = icp_from_turned_guess(0.0), icp_from_turned_guess(GUESS_ERROR_DEG)
    e = geo.relative(base.pose, turned.pose)
    if np.hypot(e[0], e[1]) > 0.01 or abs(e[2]) > np.deg2rad(0.5):
        return "C"
    return "A" if turned.iterations <= base.iterations + 3 else "B"


def check_guess(answer):
    choice = letter(answer, GUESS_CHOICES)
    if choice is None:
        return False, letter_hint(GUESS_CHOICES, answer)
    if choice == _guess_truth():
        return True, "each iteration re-matches the points, so ICP walks back from a far guess — at a cost."
    hints = {
        "A": "the first matches from a turned guess are poor: can the first steps be as good as from a near one?",
        "B": "run the cell below: does the turned start end where the near start ends?",
        "C": (
            "the first matches from a turned guess are poor, but every iteration matches again from where the "
            "last one ended: must every step go the wrong way? Run the cell below."
        ),
    }
    return False, hints[choice]


# --------------------------------------------------------------------------- 04.2 gated matching
def solution_match(src, dst, max_distance):
    d = np.linalg.norm(src[:, None, :] - dst[None, :, :], axis=2)
    j = d.argmin(axis=1)
    i = np.flatnonzero(d[np.arange(len(src)), j] <= max_distance)
    return i, j[i]


def _match_cases():
    """``(src, dst, max_distance)``: the recorded pair, its source moved off, under three gates (metres)."""
    src, dst, _ = recorded_pair()
    moved = geo.transform_points([0.1, 0.05, np.deg2rad(5.0)], src)
    return [(moved, dst, 0.03), (moved, dst, 0.1), (src, dst, 0.3)]


def check_match(fn):
    for src, dst, gate in _match_cases():
        out = fn(src.copy(), dst.copy(), gate)
        if not isinstance(out, tuple | list) or len(out) != 2:
            return False, "return two index arrays: i (source rows kept) and j (their target rows)."
        i, j = (np.asarray(v).reshape(-1) for v in out)
        if len(i) != len(j):
            return False, f"i and j must be as long as each other; yours have {len(i)} and {len(j)} entries."
        d, nearest = cKDTree(dst).query(src)
        keep = np.flatnonzero(d <= gate)
        case = f"with max_distance = {gate} m"
        if len(i) == len(src) and len(keep) < len(src):
            return False, f"{case} you keep every source point: where is the gate?"
        order = np.argsort(i, kind="stable")
        i, j = i[order].astype(int), j[order].astype(int)
        if len(np.unique(i)) < len(i):
            return False, (
                f"{case} some source points appear in i more than once: each source point gets one partner, "
                "the target point nearest to it."
            )
        if len(i) != len(keep):
            return False, (
                f"{case} {len(keep)} source points have their nearest target point within the gate; you keep "
                f"{len(i)}. Is what you compare with max_distance a distance in metres?"
            )
        if not np.array_equal(i, keep):
            return False, f"{case} you keep as many pairs as you should, but not the right source points."
        if not np.array_equal(j, nearest[keep]):
            return False, f"{case} the source points are right, some of their partners are not the nearest."
    return True, "every source point's nearest target point, pairs longer than the gate dropped."


def _wrong_match_no_gate(src, dst, max_distance):
    d = np.linalg.norm(src[:, None, :] - dst[None, :, :], axis=2)
    return np.arange(len(src)), d.argmin(axis=1)


def _wrong_match_squared(src, dst, max_distance):
    d2 = ((src[:, None, :] - dst[None, :, :]) ** 2).sum(axis=2)
    j = d2.argmin(axis=1)
    i = np.flatnonzero(d2[np.arange(len(src)), j] <= max_distance)
    return i, j[i]


def _wrong_match_other_way(src, dst, max_distance):
    j, i = solution_match(dst, src, max_distance)
    return i, j


# --------------------------------------------------------------------------- 04.3 the day-3 swap
def lidar_odometry_with_a_bug(scans, config=None):
    """Scan-to-scan lidar odometry: the pose ``[x, y, yaw]`` of every scan in the first scan's frame (it has a bug)."""
    poses = [np.zeros(3)]
    for prev, new in zip(scans[:-1], scans[1:]):
        step = icp(prev, new, config=config).pose
        poses.append(geo.compose(poses[-1], step))
    return np.array(poses)


def solution_lidar_odometry(scans, config=None):
    poses = [np.zeros(3)]
    for prev, new in zip(scans[:-1], scans[1:]):
        step = icp(new, prev, config=config).pose
        poses.append(geo.compose(poses[-1], step))
    return np.array(poses)


@lru_cache(maxsize=1)
def synthetic_drive() -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Scans ``(N_k, 2)`` of a 13-pose drive through the synthetic room and the true poses ``(13, 3)`` in the first one's frame."""
    rng = np.random.default_rng(43)
    steps = np.column_stack(
        [rng.uniform(0.08, 0.15, 12), rng.uniform(-0.02, 0.02, 12), np.deg2rad(rng.uniform(-4.0, 12.0, 12))]
    )
    path = [np.array([-1.0, -1.2, 0.2])]
    for s in steps:
        path.append(geo.compose(path[-1], s))
    path = np.array(path)
    return tuple(room_scan(p, n_beams=360) for p in path), geo.relative(path[0], path)


def check_lidar_odometry(fn):
    scans, truth = synthetic_drive()
    got = np.asarray(fn(list(scans)), dtype=float)
    if got.shape != truth.shape:
        return False, f"return one pose [x, y, yaw] per scan: shape {truth.shape}, yours {got.shape}."
    err = np.linalg.norm(got[:, :2] - truth[:, :2], axis=1)
    yaw_err = np.abs(geo.wrap_angle(got[:, 2] - truth[:, 2]))
    if err.max() < 0.01 and yaw_err.max() < np.deg2rad(0.5):
        return True, "every step is the new scan's pose in the previous one's frame, chained in order."
    if got[-1, 0] < 0 < truth[-1, 0]:
        return False, (
            "the robot drives forward, your trajectory ends behind its start: "
            "which way does each of your steps move the robot?"
        )
    first = np.flatnonzero((err > 0.01) | (yaw_err > np.deg2rad(0.5)))[0]
    return False, (
        f"the poses agree up to scan {first - 1} and then drift ({100 * err.max():.0f} cm at worst): "
        "each step is expressed in the frame of the previous scan — are they chained in that order?"
    )


def _wrong_odometry_compose_order(scans, config=None):
    poses = [np.zeros(3)]
    for prev, new in zip(scans[:-1], scans[1:]):
        poses.append(geo.compose(icp(new, prev, config=config).pose, poses[-1]))
    return np.array(poses)


EXERCISES = [
    Exercise(
        "04.1",
        "an initial guess 30° off",
        "predict",
        check_guess,
        "B",
        ("A", "C"),
    ),
    Exercise(
        "04.2",
        "nearest neighbours behind a gate",
        "implement",
        check_match,
        solution_match,
        (_wrong_match_no_gate, _wrong_match_squared, _wrong_match_other_way),
    ),
    Exercise(
        "04.3",
        "a lidar odometry that drives backwards",
        "find the bug",
        check_lidar_odometry,
        solution_lidar_odometry,
        (lidar_odometry_with_a_bug, _wrong_odometry_compose_order),
    ),
]
