"""Exercises of notebook 12 (the comparison): ATE after the fit, one relative pose error, what the gyro buys, matching times.

* 12.1 — implement the ATE RMSE of positions after a given rigid fit (checked against
  :func:`lego_slam.evaluation.ate`);
* 12.2 — implement the relative pose error of one pair of poses (checked against
  :func:`lego_slam.evaluation.relative_errors`);
* 12.3 — predict how much smaller the ATE of the gyro-fused odometry is than the wheel
  odometry's on ``room_loop`` (computed with the kit's odometry and
  :func:`lego_slam.evaluation.ate`, as :func:`lego_slam.report.comparison.compare_methods` does);
* 12.4 — find the bug in an error measurement that pairs poses by index, not by time
  (:func:`position_errors_with_a_bug`), and fix it (checked against the kit's time association).

Poses are (4, 4) homogeneous transforms or ``(N, 3)`` positions, metres; stamps in seconds.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..core import data
from ..core import geometry as geo
from ..core.trajectory import Trajectory
from ..evaluation import AssociationConfig, associate, ate, relative_errors
from ..io import open_recording
from ..odometry import DiffDriveParams, odometry_from_joints
from .exercise import Exercise, letter, letter_hint


def _path(stamps: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``(N, 3)`` SE(2) poses ``[x, y, yaw]`` of a robot driving a wavy loop (metres, radians)."""
    s = stamps / stamps[-1]
    x = 2.0 * np.cos(2 * np.pi * s) + 0.2 * np.sin(6 * np.pi * s + rng.uniform(0, 1))
    y = 1.5 * np.sin(2 * np.pi * s)
    yaw = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    return np.column_stack([x, y, yaw])


# --------------------------------------------------------------------------- 12.1 the ATE after the fit
def _ate_case(seed: int):
    """An estimate (odometry-like: rotated, shifted, drifting, noisy) and its reference, same stamps."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 60.0, 400)
    ref = _path(t, rng)
    est = (
        ref
        + np.column_stack([0.002 * t, -0.001 * t, 0.0005 * t])
        + rng.normal(0, [0.01, 0.01, 0.002], (400, 3))
    )
    offset = np.array([1.3, -0.4, rng.uniform(-np.pi, np.pi)])  # the estimate's own (odom) frame
    est = np.array([geo.compose(offset, p) for p in est])
    return (
        Trajectory.from_se2(t, est, frame_id="odom", name="estimate"),
        Trajectory.from_se2(t, ref, frame_id="map", name="reference"),
    )


def solution_ate_rmse(est_xyz, ref_xyz, R, t):
    aligned = est_xyz @ R.T + t
    return float(np.sqrt(np.mean(np.sum((ref_xyz - aligned) ** 2, axis=1))))


def check_ate_rmse(fn):
    for seed in (111, 112):
        est, ref = _ate_case(seed)
        res = ate(est, ref)
        R, t = res.alignment.R, res.alignment.t
        got = float(np.asarray(fn(est.positions.copy(), ref.positions.copy(), R.copy(), t.copy())))
        if np.isclose(got, res.rmse, rtol=1e-9, atol=1e-12):
            continue
        aligned = est.positions @ R.T + t
        err = np.linalg.norm(ref.positions - aligned, axis=1)
        if np.isclose(got, err.mean(), rtol=1e-6):
            return (
                False,
                "that is the mean of the errors; the RMSE is the square root of the mean of their squares.",
            )
        raw = np.linalg.norm(ref.positions - est.positions, axis=1)
        if np.isclose(got, np.sqrt(np.mean(raw**2)), rtol=1e-6):
            return False, (
                "the estimate is still in its own frame: apply the fit (R, t) to its positions before "
                "comparing them with the reference."
            )
        wrong = np.linalg.norm(ref.positions - (est.positions @ R + t), axis=1)
        if np.isclose(got, np.sqrt(np.mean(wrong**2)), rtol=1e-6):
            return (
                False,
                "the rotation is applied the wrong way: each row p is a point, and R p as a row is p @ R.T.",
            )
        back = np.linalg.norm((ref.positions @ R.T + t) - est.positions, axis=1)
        if np.isclose(got, np.sqrt(np.mean(back**2)), rtol=1e-6):
            return False, "the fit moves the estimate onto the reference, not the other way round."
        return False, (
            f"{got:.4f} m, the kit finds {res.rmse:.4f} m: move each estimated position with R and t, "
            "take its distance to the reference position, then the root of the mean square."
        )
    return True, "the ATE RMSE: the position error left after the best rigid fit, root mean square."


def _wrong_ate_mean(est_xyz, ref_xyz, R, t):
    return float(np.mean(np.linalg.norm(ref_xyz - (est_xyz @ R.T + t), axis=1)))


def _wrong_ate_unaligned(est_xyz, ref_xyz, R, t):
    return float(np.sqrt(np.mean(np.sum((ref_xyz - est_xyz) ** 2, axis=1))))


def _wrong_ate_untransposed(est_xyz, ref_xyz, R, t):
    return float(np.sqrt(np.mean(np.sum((ref_xyz - (est_xyz @ R + t)) ** 2, axis=1))))


# --------------------------------------------------------------------------- 12.2 one relative pose error
def solution_relative_error(P_i, P_j, Q_i, Q_j):
    P_rel = np.linalg.inv(P_i) @ P_j
    Q_rel = np.linalg.inv(Q_i) @ Q_j
    E = np.linalg.inv(Q_rel) @ P_rel
    angle = np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1.0, 1.0))
    return float(np.linalg.norm(E[:3, 3])), float(np.degrees(angle))


def _rpe_cases():
    """Pairs of true poses ``Q`` and estimates ``P`` in another frame, with a small error in the motion."""
    rng = np.random.default_rng(112)
    t = np.linspace(0.0, 60.0, 200)
    Q = np.array([geo.transform_from_se2(p) for p in _path(t, rng)])
    offset = geo.transform_from_se2([0.8, -2.0, 1.9])  # the estimate lives in its own frame
    drift = np.array([geo.transform_from_se2([0.003 * k, 0.001 * k, 0.002 * k]) for k in range(200)])
    P = offset @ Q @ drift
    P[:, :3, :3] = P[:, :3, :3] @ geo.rpy_to_matrix(0.01, -0.02, 0.0)  # a slight tilt, for a 3-D rotation
    pairs = np.column_stack([np.arange(0, 180, 7), np.arange(0, 180, 7) + rng.integers(3, 20, 26)])
    return P, Q, pairs


def check_relative_error(fn):
    P, Q, pairs = _rpe_cases()
    want_t, want_r = relative_errors(P, Q, pairs)
    for (i, j), wt, wr in zip(pairs, want_t, want_r):
        got = np.asarray(fn(P[i].copy(), P[j].copy(), Q[i].copy(), Q[j].copy()), dtype=float).reshape(-1)
        if got.shape != (2,):
            return (
                False,
                "return two numbers: the translation error (metres) and the rotation error (degrees).",
            )
        gt_, gr = got
        if np.isclose(gt_, wt, atol=1e-9) and np.isclose(gr, wr, atol=1e-6):
            continue
        world = np.linalg.norm((P[j][:3, 3] - P[i][:3, 3]) - (Q[j][:3, 3] - Q[i][:3, 3]))
        if np.isclose(gt_, world, atol=1e-9):
            return False, (
                "you compared the displacements in the trajectories' own frames, which differ here: "
                "compare the motions instead, each seen from its own start pose (P_i⁻¹ P_j and Q_i⁻¹ Q_j)."
            )
        if np.isclose(gt_, wt, atol=1e-9) and np.isclose(gr, np.radians(wr), atol=1e-8):
            return False, "the translation is right; give the rotation error in degrees."
        if np.isclose(gt_, wt, atol=1e-9):
            return (
                False,
                "the translation is right, the rotation is not: the angle of E's rotation, arccos((tr R − 1) / 2).",
            )
        return False, (
            "not the error of the relative motion yet: E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j) — undo the true motion, "
            "then apply the estimated one; its translation's length and rotation angle are the errors."
        )
    return True, "the RPE of one pair: no fit needed, since each motion is seen from its own start."


def _yaw(T: np.ndarray) -> float:
    return float(np.arctan2(T[1, 0], T[0, 0]))


def _wrong_rpe_world(P_i, P_j, Q_i, Q_j):
    trans = np.linalg.norm((P_j[:3, 3] - P_i[:3, 3]) - (Q_j[:3, 3] - Q_i[:3, 3]))
    dyaw = geo.wrap_angle((_yaw(P_j) - _yaw(P_i)) - (_yaw(Q_j) - _yaw(Q_i)))
    return float(trans), float(np.degrees(abs(dyaw)))


def _wrong_rpe_radians(P_i, P_j, Q_i, Q_j):
    trans, deg = solution_relative_error(P_i, P_j, Q_i, Q_j)
    return trans, float(np.radians(deg))


def _wrong_rpe_not_inverted(P_i, P_j, Q_i, Q_j):
    E = (np.linalg.inv(Q_i) @ Q_j) @ (np.linalg.inv(P_i) @ P_j)
    angle = np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1.0, 1.0))
    return float(np.linalg.norm(E[:3, 3])), float(np.degrees(angle))


# --------------------------------------------------------------------------- 12.3 what the gyro buys
#: the choices of 12.3: the wheel odometry's ATE divided by the gyro-fused odometry's
GYRO_CHOICES = {
    "A": "about the same (less than 1.5 times smaller)",
    "B": "several times smaller (1.5 to 20 times)",
    "C": "more than 20 times smaller",
}


@lru_cache(maxsize=1)
def odometry_ates() -> tuple[float, float]:
    """ATE RMSE (metres) on ``bags/room_loop`` of the wheel odometry and of the gyro-fused odometry.

    Both with the nominal :class:`~lego_slam.odometry.DiffDriveParams`, scored with
    :func:`lego_slam.evaluation.ate` (SE(3) fit), as in the notebook's table.
    """
    from ..slam.pipeline import wheel_gyro_odometry  # scipy: slow to import

    rec = open_recording(data.path("bags/room_loop"))
    params = DiffDriveParams()
    wheel = odometry_from_joints(rec.joints(), params)
    fused = wheel_gyro_odometry(rec, params=params)
    return ate(wheel, rec.ground_truth).rmse, ate(fused, rec.ground_truth).rmse


def gyro_gain() -> str:
    """The choice of 12.3 from the ratio of the two ATEs of :func:`odometry_ates`."""
    wheel, fused = odometry_ates()
    ratio = wheel / fused
    return "A" if ratio < 1.5 else ("B" if ratio <= 20 else "C")


def check_gyro(answer):
    choice = letter(answer, GYRO_CHOICES)
    if choice is None:
        return False, letter_hint(GYRO_CHOICES, answer)
    if choice == gyro_gain():
        return True, (
            "a heading error turns every metre driven afterwards into a sideways error; the gyro removes "
            "most of it, and what remains is the wheels' distance scale."
        )
    return False, (
        f"not {GYRO_CHOICES[choice]}: which of the wheels' two errors grows faster along a 12 m loop — "
        "a distance off by a percent or two, or a heading that picks up an error at every turn? "
        "And which of the two does the gyro replace?"
    )


# --------------------------------------------------------------------------- 12.4 comparing at the wrong times
def position_errors_with_a_bug(est_t, est_xy, ref_t, ref_xy):
    """Distance (metres) between each estimated position and the true one (it has a bug).

    ``est_t`` (N,) and ``ref_t`` (M,) are stamps in seconds, ``est_xy`` (N, 2) and
    ``ref_xy`` (M, 2) positions in the same frame, metres.
    """
    n = min(len(est_t), len(ref_t))
    return np.linalg.norm(est_xy[:n] - ref_xy[:n], axis=1)


def solution_position_errors(est_t, est_xy, ref_t, ref_xy):
    true_xy = np.column_stack([np.interp(est_t, ref_t, ref_xy[:, 0]), np.interp(est_t, ref_t, ref_xy[:, 1])])
    return np.linalg.norm(est_xy - true_xy, axis=1)


def _times_case():
    """A reference at 50 Hz and an estimate at an uneven 9–11 Hz inside its span, a few cm off."""
    rng = np.random.default_rng(114)
    ref_t = np.arange(0.0, 30.0, 0.02)
    est_t = 0.013 + np.cumsum(rng.uniform(0.09, 0.11, 280))
    est_t = est_t[est_t < ref_t[-1]]
    ref = _path(ref_t, rng)
    true_at_est = np.column_stack([np.interp(est_t, ref_t, ref[:, k]) for k in range(3)])
    est = true_at_est + rng.normal(0.0, [0.02, 0.02, 0.0], true_at_est.shape)
    return (
        Trajectory.from_se2(est_t, est, name="estimate"),
        Trajectory.from_se2(ref_t, ref, name="reference"),
    )


def check_position_errors(fn):
    est, ref = _times_case()
    got = np.asarray(
        fn(est.stamps.copy(), est.positions[:, :2].copy(), ref.stamps.copy(), ref.positions[:, :2].copy()),
        dtype=float,
    ).reshape(-1)
    if got.shape != (len(est),):
        return False, f"return one error per estimated pose, {len(est)} of them; yours has {got.size}."
    want = ate(est, ref, align="none").errors  # the reference interpolated at the estimate's stamps
    if np.allclose(got, want, atol=1e-9):
        return (
            True,
            "each estimated pose against the truth at the same time: interpolated between two samples.",
        )
    a = associate(est, ref, AssociationConfig(method="nearest"))
    if len(a) == len(est) and np.allclose(
        got, np.linalg.norm(a.est.positions - a.ref.positions, axis=1), atol=1e-9
    ):
        return True, (
            "each estimated pose against the nearest true pose in time — fine at 50 Hz; "
            "the kit interpolates between the two samples around it."
        )
    buggy = position_errors_with_a_bug(est.stamps, est.positions[:, :2], ref.stamps, ref.positions[:, :2])
    if np.allclose(got, buggy, atol=1e-9):
        return False, (
            "still pose k against pose k: the estimate has about 10 poses a second, the truth 50 — "
            "look at est_t and ref_t for the same index."
        )
    return False, (
        "not the errors at matching times yet: for each estimated pose, find where the truth was at that "
        "pose's stamp (between the two true samples around it), then take the distance."
    )


def _wrong_times_every_fifth(est_t, est_xy, ref_t, ref_xy):
    return np.linalg.norm(est_xy - ref_xy[::5][: len(est_xy)], axis=1)


EXERCISES = [
    Exercise(
        "12.1",
        "the ATE after the fit",
        "implement",
        check_ate_rmse,
        solution_ate_rmse,
        (_wrong_ate_mean, _wrong_ate_unaligned, _wrong_ate_untransposed),
    ),
    Exercise(
        "12.2",
        "the error of one relative motion",
        "implement",
        check_relative_error,
        solution_relative_error,
        (_wrong_rpe_world, _wrong_rpe_radians, _wrong_rpe_not_inverted),
    ),
    Exercise(
        "12.3",
        "what the gyro buys",
        "predict",
        check_gyro,
        "B",
        ("A", "C"),
    ),
    Exercise(
        "12.4",
        "errors at the wrong times",
        "find the bug",
        check_position_errors,
        solution_position_errors,
        (position_errors_with_a_bug, _wrong_times_every_fifth),
    ),
]
