"""Exercises of notebook 07 (pose graph): one edge's error, a weak loop closure, a Jacobian with a bug.

The checkers compare with the kit: :func:`lego_slam.posegraph.graph.edge_errors`
(random edges, headings near ±π), :func:`lego_slam.posegraph.optimize` on the
square drive of the notebook, and :func:`lego_slam.posegraph.linearize`
(random edges at headings far from zero).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..core.geometry import compose, relative, rot2, wrap_angle
from ..posegraph import PoseGraph, information_from_covariance, linearize, optimize
from ..posegraph.graph import edge_errors
from ..posegraph.linearize import log_chart
from .exercise import Exercise, letter, letter_hint

#: the square drive of the notebook: 16 steps of 0.75 m, a 90° left turn after every 4th
SQUARE_STEPS = 16
SQUARE_STEP = 0.75
#: heading bias of the odometry per step (radians): the wheels make every step turn a little left
SQUARE_BIAS = float(np.deg2rad(2.5))
#: standard deviations [x, y, yaw] of one odometry step and of the loop closure (metres, radians)
SQUARE_SIGMA = (0.02, 0.02, float(np.deg2rad(1.0)))


def square_drive(seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """True poses and odometry increments of a robot driving once around a 3 × 3 m square.

    Parameters
    ----------
    seed : int
        Seed of the odometry noise.

    Returns
    -------
    truth : (17, 3) float
        ``[x, y, yaw]`` of the robot before and after each step (metres, radians); the last
        pose is the first one again.
    odometry : (16, 3) float
        Measured increments ``[dx, dy, dyaw]``, each in the frame of the pose before the step:
        the true step with a small noise and a heading bias of :data:`SQUARE_BIAS`.
    """
    rng = np.random.default_rng(seed)
    turn = np.where(np.arange(1, SQUARE_STEPS + 1) % 4 == 0, np.pi / 2, 0.0)
    steps = np.column_stack([np.full(SQUARE_STEPS, SQUARE_STEP), np.zeros(SQUARE_STEPS), turn])
    truth = [np.zeros(3)]
    for z in steps:
        truth.append(compose(truth[-1], z))
    noise = np.column_stack(
        [rng.normal(0.0, 0.01, (SQUARE_STEPS, 2)), rng.normal(0.0, np.deg2rad(0.3), SQUARE_STEPS)]
    )
    odometry = steps + noise + np.array([0.0, 0.0, SQUARE_BIAS])
    return np.array(truth), odometry


def square_graph(loop_scale: float | None = 1.0, seed: int = 7) -> tuple[PoseGraph, np.ndarray]:
    """The square drive as a pose graph: odometry edges, and one loop closure last node → node 0.

    Parameters
    ----------
    loop_scale : float or None
        The loop edge's information is ``loop_scale`` times an odometry edge's; None: no loop edge.
    seed : int
        Seed of :func:`square_drive`.

    Returns
    -------
    graph : PoseGraph
        Nodes at the dead-reckoned poses, node 0 fixed.
    truth : (17, 3) float
    """
    truth, odometry = square_drive(seed)
    info = information_from_covariance(np.diag(np.square(SQUARE_SIGMA)))
    graph = PoseGraph()
    graph.add_node([0.0, 0.0, 0.0], fixed=True)
    for k, z in enumerate(odometry):
        graph.add_node(compose(graph.poses_list[-1], z))
        graph.add_odometry_edge(k, k + 1, z, information=info)
    if loop_scale is not None:
        graph.add_loop_edge(SQUARE_STEPS, 0, [0.0, 0.0, 0.0], information=loop_scale * info)
    return graph, truth


# --------------------------------------------------------------------------- 07.1 one edge's error
def _edge_cases() -> np.ndarray:
    """(K, 9) rows ``[xi, xj, z]``: random edges, and edges whose headings straddle ±π."""
    rng = np.random.default_rng(71)
    k = 200
    xy = rng.uniform(-5.0, 5.0, (k, 4))
    ang = rng.uniform(-np.pi, np.pi, (k, 2))
    zt = rng.uniform(-2.0, 2.0, (k, 2))
    za = rng.uniform(-np.pi, np.pi, k)
    cases = np.column_stack([xy[:, :2], ang[:, 0], xy[:, 2:], ang[:, 1], zt, za])
    near = []
    for a, b, dz in [
        (3.1, -3.1, 0.05),
        (-3.1, 3.1, -0.05),
        (3.0, -3.0, 0.0),
        (0.2, -0.1, 3.1),
        (-3.1, 3.1, 3.1),
    ]:
        near.append([1.0, 2.0, a, 1.5, 1.0, b, 0.5, -1.0, dz])
    return np.vstack([np.array(near), cases])


def _kit_error(xi, xj, z) -> np.ndarray:
    poses = np.array([xi, xj], dtype=float)
    return edge_errors(poses, np.array([0]), np.array([1]), np.asarray(z, dtype=float)[None])[0]


def solution_edge_error(xi, xj, z):
    d = relative(xi, xj)  # X_i⁻¹ X_j: pose j in the frame of pose i
    e = relative(z, d)  # Z⁻¹ (X_i⁻¹ X_j): what is left once the measurement is taken out
    return np.array([e[0], e[1], wrap_angle(e[2])])


def check_edge_error(fn):
    rows = _edge_cases()
    logs = 0
    for row in rows:
        xi, xj, z = row[:3], row[3:6], row[6:]
        want = _kit_error(xi, xj, z)
        got = np.asarray(fn(xi.copy(), xj.copy(), z.copy()), dtype=float).reshape(-1)
        if got.shape != (3,):
            return False, f"return the error as 3 numbers [ex, ey, eθ]; yours has shape {got.shape}."
        if np.allclose(got, want, atol=1e-8):
            continue
        if np.allclose(got, log_chart(want[None])[0], atol=1e-8):
            logs += 1  # the SE(2) logarithm of the same relative pose: also a correct error
            continue
        case = f"x_i = {np.round(xi, 2).tolist()}, x_j = {np.round(xj, 2).tolist()}, z = {np.round(z, 2).tolist()}"
        if np.allclose(got[:2], want[:2], atol=1e-8):
            dth = got[2] - want[2]
            if abs(abs(dth) - 2 * np.pi) < 1e-6 or abs(got[2]) > np.pi + 1e-9:
                return False, (
                    f"your angle is not wrapped: for {case} it is {got[2]:.3f} rad, {dth:+.3f} from the kit's. "
                    "Headings of π − 0.04 and −π + 0.04 are 0.08 rad apart, not 6.2: wrap the angle to [−π, π)."
                )
            return (
                False,
                f"the translation is right but the angle is not: for {case} the kit's is {want[2]:.4f} rad.",
            )
        d_world = xj[:2] - xi[:2]
        for t in (d_world - z[:2], rot2(z[2]).T @ (d_world - z[:2])):
            if np.allclose(got[:2], t, atol=1e-8):
                return False, (
                    "you expressed the difference in the world frame, not in the frame of pose i: the "
                    "measurement z says where j is as seen from i, so first rotate t_j − t_i by R(θ_i)ᵀ."
                )
        u = rot2(xi[2]).T @ d_world
        if np.allclose(got[:2], u - z[:2], atol=1e-8):
            return False, (
                "you subtracted z from X_i⁻¹X_j component by component. The error is Z⁻¹(X_i⁻¹X_j): the "
                "leftover translation must be expressed in the frame of z, i.e. rotated by R(θ_z)ᵀ too."
            )
        if np.allclose(got, -want, atol=1e-8) or np.allclose(got, _kit_error(xj, xi, z), atol=1e-8):
            return (
                False,
                "your error has its ends swapped: z is pose j in the frame of pose i, so start from X_i⁻¹ X_j.",
            )
        return (
            False,
            f"for {case} the kit's error is {np.round(want, 4).tolist()}, yours {np.round(got, 4).tolist()}.",
        )
    if logs:
        return True, (
            "that is the SE(2) logarithm of Z⁻¹(X_i⁻¹X_j), the error GTSAM uses; the kit (like g2o) reads "
            "[x, y, θ] off the relative pose instead. The two agree to first order."
        )
    return True, "the kit's edge error, angle wrapped, on random edges and near ±π."


def _wrong_error_unwrapped(xi, xj, z):
    e = relative(z, relative(xi, xj))
    return np.array([e[0], e[1], xj[2] - xi[2] - z[2]])


def _wrong_error_world(xi, xj, z):
    return np.array([xj[0] - xi[0] - z[0], xj[1] - xi[1] - z[1], wrap_angle(xj[2] - xi[2] - z[2])])


def _wrong_error_subtract_z(xi, xj, z):
    d = relative(xi, xj)
    return np.array([d[0] - z[0], d[1] - z[1], wrap_angle(d[2] - z[2])])


# --------------------------------------------------------------------------- 07.2 a weak loop closure
#: the loop edge's information relative to an odometry edge's, in exercise 07.2
WEAK_LOOP = 0.01


@lru_cache(maxsize=1)
def weak_loop_outcome() -> float:
    """Share of the square's gap (last pose to first, metres / metres) left after optimising with a weak loop edge."""
    graph, _ = square_graph(WEAK_LOOP)
    before = graph.poses
    after = optimize(graph).poses
    gap = np.linalg.norm(before[-1, :2] - before[0, :2])
    return float(np.linalg.norm(after[-1, :2] - after[0, :2]) / gap)


def check_weak_loop(answer):
    choice = letter(answer, ("A", "B", "C"))
    if choice is None:
        return False, letter_hint(("A", "B", "C"), answer)
    left = weak_loop_outcome()
    truth = "A" if left < 0.1 else ("C" if left > 0.9 else "B")
    if choice == truth:
        return True, (
            "the optimiser weighs every edge by its information: a loop edge 100 times weaker than one "
            "odometry step is about as uncertain as the whole drift, so the two meet half-way."
        )
    if choice == "A":
        return False, (
            "a single edge does not win by being there: each edge's error is multiplied by its information. "
            "Compare the loop edge's variance with the variance the 16 odometry steps pile up."
        )
    if choice == "C":
        return False, (
            "a weak edge is not a disabled one: its information is small but not zero, and the odometry "
            "edges' own uncertainty lets them bend. Who gives way, and by how much?"
        )
    return False, "run the cell below and look at the gap between the last pose and the first."


# --------------------------------------------------------------------------- 07.3 a Jacobian with a bug
def jacobians_with_a_bug(xi, xj, z):
    """A = ∂e/∂x_i and B = ∂e/∂x_j (3 × 3 each) of the edge error t2v(Z⁻¹ X_i⁻¹ X_j)."""
    cz, sz = np.cos(z[2]), np.sin(z[2])
    dx, dy = xj[0] - xi[0], xj[1] - xi[1]  # t_j − t_i
    c, s = np.cos(xi[2] + z[2]), np.sin(xi[2] + z[2])
    B = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    A = -B
    A[0, 2] = cz * dy - sz * dx  # ∂e_x/∂θ_i
    A[1, 2] = -sz * dy - cz * dx  # ∂e_y/∂θ_i
    return A, B


def numeric_jacobians(xi, xj, z, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference ``∂e/∂x_i`` and ``∂e/∂x_j`` (3 × 3 each) of the kit's edge error.

    Parameters
    ----------
    xi, xj : (3,) float
        Poses ``[x, y, yaw]`` (metres, radians).
    z : (3,) float
        Measurement: pose ``j`` in the frame of pose ``i``.
    h : float
        Step of the differences (metres or radians).
    """
    xi, xj, z = (np.asarray(v, dtype=float) for v in (xi, xj, z))
    out = []
    for which in (0, 1):
        J = np.zeros((3, 3))
        for k in range(3):
            d = np.zeros(3)
            d[k] = h
            a = [xi + d, xj] if which == 0 else [xi, xj + d]
            b = [xi - d, xj] if which == 0 else [xi, xj - d]
            diff = _kit_error(*a, z) - _kit_error(*b, z)
            diff[2] = wrap_angle(diff[2])
            J[:, k] = diff / (2 * h)
        out.append(J)
    return out[0], out[1]


def _kit_jacobians(xi, xj, z) -> tuple[np.ndarray, np.ndarray]:
    _, A, B = linearize(np.array([xi, xj], dtype=float), np.array([0]), np.array([1]), np.asarray(z)[None])
    return A[0], B[0]


def solution_jacobians(xi, xj, z):
    ci, si = np.cos(xi[2]), np.sin(xi[2])
    cz, sz = np.cos(z[2]), np.sin(z[2])
    dx, dy = xj[0] - xi[0], xj[1] - xi[1]
    ux, uy = ci * dx + si * dy, -si * dx + ci * dy
    c, s = np.cos(xi[2] + z[2]), np.sin(xi[2] + z[2])
    B = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    A = -B
    A[0, 2] = cz * uy - sz * ux  # the lever arm t_j − t_i, in the frame of pose i
    A[1, 2] = -sz * uy - cz * ux
    return A, B


def check_jacobians(fn):
    rows = _edge_cases()[5:]  # random edges: headings far from zero
    for row in rows[:100]:
        xi, xj, z = row[:3], row[3:6], row[6:]
        out = fn(xi.copy(), xj.copy(), z.copy())
        if not isinstance(out, tuple | list) or len(out) != 2:
            return False, "return the two Jacobians as a pair (A, B)."
        A, B = (np.asarray(m, dtype=float) for m in out)
        if A.shape != (3, 3) or B.shape != (3, 3):
            return False, f"A and B are 3 × 3 each; yours are {A.shape} and {B.shape}."
        wA, wB = _kit_jacobians(xi, xj, z)
        if np.allclose(A, wA, atol=1e-8) and np.allclose(B, wB, atol=1e-8):
            continue
        if not np.allclose(B, wB, atol=1e-8):
            return False, (
                "B = ∂e/∂x_j is no longer right: the bug is in A only, keep B as it was."
                if np.allclose(A, wA, atol=1e-8)
                else "both A and B differ from the kit's: start again from the function as printed, B was right."
            )
        if np.allclose(A[:, :2], wA[:, :2], atol=1e-8) and np.allclose(A[2], wA[2], atol=1e-8):
            bug = jacobians_with_a_bug(xi, xj, z)[0]
            if np.allclose(A, bug, atol=1e-8):
                return False, (
                    f"still the bug: at θ_i = {xi[2]:.2f} rad column 3 of A (∂e/∂θ_i) differs from the finite "
                    "differences. It is right only when θ_i = 0: in which frame must the lever arm t_j − t_i be?"
                )
            return (
                False,
                "column 3 of A (∂e_x/∂θ_i, ∂e_y/∂θ_i) is still wrong: compare it with numeric_jacobians.",
            )
        return (
            False,
            "only column 3 of A (the derivative with respect to θ_i) needed a change; the rest was right.",
        )
    return True, "the kit's Jacobians at every heading: the lever arm is t_j − t_i in the frame of pose i."


def _wrong_jacobians_sign(xi, xj, z):
    A, B = solution_jacobians(xi, xj, z)
    A[:2, 2] = -A[:2, 2]
    return A, B


def _wrong_jacobians_no_rotation(xi, xj, z):
    A, _ = solution_jacobians(xi, xj, z)
    return A, np.eye(3)


EXERCISES = [
    Exercise(
        "07.1",
        "one edge's error",
        "implement",
        check_edge_error,
        solution_edge_error,
        (_wrong_error_unwrapped, _wrong_error_world, _wrong_error_subtract_z),
    ),
    Exercise("07.2", "a weak loop closure", "predict", check_weak_loop, "B", ("A", "C")),
    Exercise(
        "07.3",
        "a Jacobian that is right only facing east",
        "find the bug",
        check_jacobians,
        solution_jacobians,
        (jacobians_with_a_bug, _wrong_jacobians_sign, _wrong_jacobians_no_rotation),
    ),
]
