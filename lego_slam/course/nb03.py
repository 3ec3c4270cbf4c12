"""Exercises of notebook 03 (ICP basics): the SVD step, the printed Listing 1's bug, swapping the scans.

* 03.1 — implement the SVD step of Listing 1 (checked against
  :func:`lego_slam.icp.best_fit_transform` on random rigid motions and on a mirror);
* 03.2 — find the bug of :func:`listing1_as_printed`, the report's Listing 1 as it was
  printed (the truth: the one fix that alone makes it converge, found by running each);
* 03.3 — predict what ICP returns when ``src`` and ``dst`` are swapped (the truth is
  computed with :func:`lego_slam.icp.icp`).

Points are rows of ``(N, 2)`` arrays in metres; ``src`` (P, Sₙ) is the new scan,
``dst`` (Q, Sₙ₋₁) the previous one, and the transform sought moves ``src`` onto
``dst``: ``q ≈ R p + t``.
"""

from __future__ import annotations

import ast
import html
import inspect
import textwrap
from functools import lru_cache

import numpy as np

from ..core import geometry as geo
from ..icp import ICPConfig, best_fit_transform, icp
from ..icp.synthetic import room_scan
from .exercise import Exercise, letter, letter_hint

#: the report's synthetic test: dst is src moved by dx = 1 m, dy = 2 m and turned 30° counter-clockwise
REPORT_TRUTH = (1.0, 2.0, float(np.deg2rad(30.0)))


def report_pair() -> tuple[np.ndarray, np.ndarray]:
    """``src, dst`` of the report's synthetic test in the room of :func:`lego_slam.icp.synthetic.room_scan`."""
    src = room_scan([0.0, 0.0, 0.0], n_beams=360)
    return src, geo.transform_points(np.array(REPORT_TRUTH), src)


def source_of(fn, docstring: bool = True) -> str:
    """The source of ``fn`` as text, without its docstring when ``docstring`` is False."""
    source = textwrap.dedent(inspect.getsource(fn))
    if docstring:
        return source
    node = ast.parse(source).body[0]
    first = node.body[0]
    if (
        isinstance(first, ast.Expr)
        and isinstance(first.value, ast.Constant)
        and isinstance(first.value.value, str)
    ):
        lines = source.splitlines(keepends=True)
        return "".join(lines[: first.lineno - 1] + lines[first.end_lineno :])
    return source


def side_by_side(left_title: str, left: str, right_title: str, right: str) -> str:
    """HTML of two code listings in two columns, each under its title (for ``IPython.display.HTML``)."""
    column = (
        '<div style="flex: 1; min-width: 0"><b>{}</b>'
        '<pre style="font-size: 12px; white-space: pre-wrap">{}</pre></div>'
    )
    return (
        '<div style="display: flex; gap: 1.5em">'
        + column.format(html.escape(left_title), html.escape(left))
        + column.format(html.escape(right_title), html.escape(right))
        + "</div>"
    )


# --------------------------------------------------------------------------- the report's listing
def listing1_as_printed(S_n, S_prev):
    """One ICP iteration as the report's Listing 1 printed it, line by line (points are rows)."""
    mean_p = S_n.mean(axis=0)
    mean_q = S_prev.mean(axis=0)
    Cov = np.zeros((2, 2))

    for p_i in S_n:
        q_i = S_prev[np.argmin(np.linalg.norm(S_prev - p_i, axis=1))]
        Cov += np.outer(q_i - mean_q, p_i - mean_p)

    U, S, Vh = np.linalg.svd(Cov)
    R = Vh.T @ U.T
    t = mean_q - R @ mean_p

    return t, R


def iterate(step, src: np.ndarray, dst: np.ndarray, iterations: int = 40) -> np.ndarray:
    """Repeat one ICP ``step(moved_src, dst) -> (t, R)`` and return the accumulated ``[dx, dy, yaw]``.

    Parameters
    ----------
    step : callable
        One iteration, e.g. :func:`listing1_as_printed`; it returns ``t (2,)`` and ``R (2, 2)``.
    src, dst : (N, 2), (M, 2) float
        Metres.
    iterations : int
    """
    T = np.eye(3)
    moved = np.array(src, dtype=float)
    for _ in range(iterations):
        t, R = step(moved, dst)
        update = np.eye(3)
        update[:2, :2], update[:2, 2] = R, t
        T = update @ T
        moved = src @ T[:2, :2].T + T[:2, 2]
    return np.array([T[0, 2], T[1, 2], np.arctan2(T[1, 0], T[0, 0])])


def _listing1_with_fixes(S_n, S_prev, fixes: frozenset[str]):
    """:func:`listing1_as_printed` with some of its three differences from the kit fixed ("A", "B", "C")."""
    d2 = ((S_n[:, None, :] - S_prev[None, :, :]) ** 2).sum(-1)
    q = S_prev[d2.argmin(axis=1)]
    mean_p = S_n.mean(axis=0)
    mean_q = q.mean(axis=0) if "A" in fixes else S_prev.mean(axis=0)
    a, b = S_n - mean_p, q - mean_q
    Cov = a.T @ b if "B" in fixes else b.T @ a
    U, _, Vh = np.linalg.svd(Cov)
    R = Vh.T @ U.T
    if "C" in fixes and np.linalg.det(R) < 0:
        Vh[-1, :] *= -1.0
        R = Vh.T @ U.T
    return mean_q - R @ mean_p, R


LISTING_CHOICES = {
    "A": "mean_q is the mean of all of S_prev, not of the matched points q_i",
    "B": "Cov adds up outer(q_i − mean_q, p_i − mean_p): q first, p second",
    "C": "no fix for a reflection (det R = −1)",
}


@lru_cache(maxsize=1)
def _listing_truth() -> str:
    """The one difference whose fix alone makes the printed listing find the report's motion."""
    src, dst = report_pair()
    truth = np.array(REPORT_TRUTH)
    found = []
    for key in LISTING_CHOICES:
        pose = iterate(lambda p, q, f=frozenset(key): _listing1_with_fixes(p, q, f), src, dst)
        if np.allclose(pose, truth, atol=1e-6):
            found.append(key)
    return found[0] if len(found) == 1 else "?"


def check_listing_bug(answer):
    choice = letter(answer, LISTING_CHOICES)
    if choice is None:
        return False, letter_hint(LISTING_CHOICES, answer)
    if choice == _listing_truth():
        return True, (
            "with points as rows, outer(q, p) is the transpose of the matrix R = Vhᵀ Uᵀ expects, and the "
            "transpose's SVD gives the inverse rotation. A and C are real weaknesses too; the kit fixes all three."
        )
    hints = {
        "A": (
            "the mean subtracted from q cannot change Cov: the centred p_i add up to zero. It moves t, "
            "not R — and it is R that turns the wrong way."
        ),
        "B": "fix that line alone and iterate again: does it reach the truth?",
        "C": "a reflection has det(R) = −1: print det(R) of the listing's step. Is it a mirror here?",
    }
    return False, hints[choice]


# --------------------------------------------------------------------------- 03.1 the SVD step
def solution_best_fit_transform(p, q):
    mean_p, mean_q = p.mean(axis=0), q.mean(axis=0)
    H = (p - mean_p).T @ (q - mean_q)
    U, _, Vh = np.linalg.svd(H)
    R = Vh.T @ U.T
    if np.linalg.det(R) < 0:
        Vh[-1, :] *= -1
        R = Vh.T @ U.T
    return R, mean_q - R @ mean_p


def _svd_cases():
    """``(name, p, q)`` pairs: exact rigid motions, a noisy one, and a mirror image."""
    rng = np.random.default_rng(31)
    cases = []
    for k in range(6):
        p = rng.uniform(-2, 2, (40, 2))
        pose = rng.uniform([-2, -2, -np.pi], [2, 2, np.pi])
        cases.append((f"random motion {k + 1}", p, geo.transform_points(pose, p)))
    p = rng.uniform(-2, 2, (40, 2))
    cases.append(
        ("a noisy motion", p, geo.transform_points([0.3, -0.1, 0.5], p) + rng.normal(0, 0.01, (40, 2)))
    )
    src = room_scan([0.0, 0.0, 0.0], n_beams=90)
    cases.append(("a mirrored scan", src, src * [1.0, -1.0]))
    return cases


def check_best_fit_transform(fn):
    for name, p, q in _svd_cases():
        out = fn(p.copy(), q.copy())
        if not isinstance(out, tuple | list) or len(out) != 2:
            return False, "return two things: R (2×2) and t (2,)."
        R, t = (np.asarray(v, dtype=float) for v in out)
        if R.shape != (2, 2) or t.reshape(-1).shape != (2,):
            return False, f"R must be 2×2 and t have 2 numbers; yours have shapes {R.shape} and {t.shape}."
        t = t.reshape(2)
        R_kit, t_kit = best_fit_transform(p, q)
        if np.linalg.det(R) < 0:
            return False, (
                f"on {name} your R has det(R) = {np.linalg.det(R):.2f}: a mirror, not a rotation. "
                "What does the section above do about it?"
            )
        if not np.allclose(R, R_kit, atol=1e-9):
            if np.allclose(R, R_kit.T, atol=1e-9):
                return False, f"on {name} your R turns the wrong way: check the order of the SVD's factors."
            return False, f"R is off on {name}: centre both sets, H = Σ (p − p̄)ᵀ(q − q̄), then the SVD."
        if not np.allclose(t, t_kit, atol=1e-9):
            if np.allclose(t, q.mean(0) - p.mean(0), atol=1e-9):
                return False, "R is right, t is not: the mean of p must be turned by R before it is compared."
            return False, f"R is right, t is off on {name}: t moves R·p̄ onto q̄."
    return True, "R and t as the kit's best_fit_transform, mirror included."


def _wrong_svd_no_reflection_fix(p, q):
    mean_p, mean_q = p.mean(axis=0), q.mean(axis=0)
    U, _, Vh = np.linalg.svd((p - mean_p).T @ (q - mean_q))
    R = Vh.T @ U.T
    return R, mean_q - R @ mean_p


def _wrong_svd_t_without_R(p, q):
    R, _ = solution_best_fit_transform(p, q)
    return R, q.mean(axis=0) - p.mean(axis=0)


def _wrong_svd_factors_swapped(p, q):
    mean_p, mean_q = p.mean(axis=0), q.mean(axis=0)
    U, _, Vh = np.linalg.svd((p - mean_p).T @ (q - mean_q))
    R = U @ Vh
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vh
    return R, mean_q - R @ mean_p


# --------------------------------------------------------------------------- 03.3 swapping src and dst
SWAP_CHOICES = {
    "A": "the same transform",
    "B": "its inverse",
    "C": "its transpose: the rotation turned back, the same translation",
}


@lru_cache(maxsize=1)
def _swap_truth() -> str:
    src, dst = report_pair()
    cfg = ICPConfig(method="p2p", correspondence="nn", max_distance=np.inf, max_iterations=100)
    forward = icp(src, dst, config=cfg).pose
    back = icp(dst, src, config=cfg).pose
    candidates = {
        "A": forward,
        "B": geo.inverse(forward),
        "C": np.array([forward[0], forward[1], -forward[2]]),
    }
    for key, pose in candidates.items():
        if np.allclose(pose[:2], back[:2], atol=1e-6) and abs(geo.wrap_angle(pose[2] - back[2])) < 1e-6:
            return key
    return "?"


def check_swap(answer):
    choice = letter(answer, SWAP_CHOICES)
    if choice is None:
        return False, letter_hint(SWAP_CHOICES, answer)
    if choice == _swap_truth():
        return True, "where the old scan is seen from the new one: the opposite motion."
    hints = {
        "A": (
            "the swapped call moves dst onto src: if src → dst is a step forward and a left turn, "
            "what is dst → src?"
        ),
        "B": "run the cell below and compare the two poses.",
        "C": (
            "undoing a motion undoes the turn, and also the shift — seen from the new pose, in the new "
            "frame. Is that still (dx, dy)?"
        ),
    }
    return False, hints[choice]


EXERCISES = [
    Exercise(
        "03.1",
        "the SVD step",
        "implement",
        check_best_fit_transform,
        solution_best_fit_transform,
        (_wrong_svd_no_reflection_fix, _wrong_svd_t_without_R, _wrong_svd_factors_swapped),
    ),
    Exercise(
        "03.2",
        "the printed Listing 1 turns the wrong way",
        "find the bug",
        check_listing_bug,
        "B",
        ("A", "C", "Vh"),
    ),
    Exercise(
        "03.3",
        "swapping src and dst",
        "predict",
        check_swap,
        "B",
        ("A", "C"),
    ),
]
