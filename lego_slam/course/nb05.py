"""Exercises of notebook 05 (correspondences): one link per target point, the point-to-line residual, the gate, the basin.

The checkers build their cases with the kit's own ICP: :func:`lego_slam.icp.core._match`
gives the correspondences (``correspondence="unique"``, ``method="p2l"``) a
student's function must reproduce, and :func:`lego_slam.icp.icp` on a scan pair of
the bundled ``room_loop`` recording decides what a tighter ``max_distance`` does, and
the ICP explorer's own registration (:func:`lego_slam.viz.icp.explorer_register`)
from rotated initial guesses where its basin of convergence ends.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..core import data
from ..core import geometry as geo
from ..io import open_recording
from .exercise import Exercise, letter, letter_hint


# --------------------------------------------------------------------------- 05.1 one-to-one ("unique")
def _candidates(moved: np.ndarray, target: np.ndarray, max_distance: float):
    """Nearest-neighbour candidates of ``moved`` (N, 2) in ``target`` (M, 2) and the kit's one-to-one pairs.

    Returns
    -------
    src, dst : (K,) int
        Candidate pairs (source row, target row) within ``max_distance`` metres.
    dist : (K,) float
        Their lengths, metres.
    kit : set of (int, int)
        The pairs the kit keeps with ``correspondence="unique"``.
    """
    # scipy (the KD-tree): slow to import
    from ..icp import ICPConfig, ICPTarget
    from ..icp.core import _match  # scipy: slow to import

    tgt = ICPTarget(target)
    d, j = tgt.tree.query(moved, k=1, distance_upper_bound=max_distance)
    src = np.flatnonzero(d < np.inf)
    cfg = ICPConfig(method="p2p", correspondence="unique", max_distance=max_distance)
    m = _match(moved, tgt, cfg, None, None)
    return src, j[src], d[src], set(zip(m.src.tolist(), m.dst.tolist()))


def _unique_cases():
    """Cases for 05.1: a dense scan onto a sparse one, a crowd around one target point, random points, none."""
    from ..icp.synthetic import room_scan  # the icp package loads scipy

    rng = np.random.default_rng(5)
    dense = room_scan([0.3, 0.2, 0.1], n_beams=720, noise=0.01, rng=rng)
    sparse = room_scan([0.0, 0.0, 0.0], n_beams=120, noise=0.01, rng=rng)
    dense = geo.transform_points([0.3, 0.2, 0.1], dense)  # into the room frame, like a good guess
    sparse = geo.transform_points([0.0, 0.0, 0.0], sparse)
    crowd = rng.normal([0.0, 0.0], 0.05, size=(40, 2))
    posts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [3.0, 3.0]])
    a = rng.uniform(-2, 2, size=(300, 2))
    b = rng.uniform(-2, 2, size=(200, 2))
    return [
        ("a dense scan onto a sparse one", dense, sparse, 0.3),
        ("forty source points around one target point", crowd, posts, 0.5),
        ("random points", a, b, 0.2),
        ("no candidate pair at all", a, b + 100.0, 0.2),
    ]


def solution_one_to_one(src_idx, dst_idx, dist):
    order = np.argsort(dist, kind="stable")  # shortest links first
    _, first = np.unique(dst_idx[order], return_index=True)  # the first (shortest) link of each target
    keep = np.sort(order[first])
    return src_idx[keep], dst_idx[keep]


def check_one_to_one(fn):
    for name, moved, target, gate in _unique_cases():
        src, dst, dist, kit = _candidates(moved, target, gate)
        out = fn(src.copy(), dst.copy(), dist.copy())
        if not isinstance(out, tuple | list) or len(out) != 2:
            return False, "return two arrays: the source rows and the target rows of the pairs you keep."
        s = np.asarray(out[0]).astype(int).ravel()
        t = np.asarray(out[1]).astype(int).ravel()
        if len(s) != len(t):
            return (
                False,
                f"{name}: {len(s)} source rows but {len(t)} target rows; return one of each per pair.",
            )
        got = set(zip(s.tolist(), t.tolist()))
        candidates = set(zip(src.tolist(), dst.tolist()))
        if not got <= candidates:
            return False, f"{name}: {len(got - candidates)} of your pairs were not among the candidates."
        shared = len(t) - len(np.unique(t))
        if shared:
            return False, f"{name}: {shared} of your links still go to a target point that already has one."
        lost = len(set(dst.tolist()) - set(t.tolist()))
        if lost:
            return False, (
                f"{name}: {lost} target points chosen by some source point end up with no link at all; "
                "one-to-one keeps one link for every target point that had any."
            )
        if got != kit:
            length = dict(zip(zip(src.tolist(), dst.tolist()), dist.tolist()))
            best = {}
            for (_, j), d in length.items():
                best[j] = min(best.get(j, math.inf), d)
            worse = sum(length[p] > best[p[1]] for p in got)
            return False, (
                f"{name}: one link per target point, but for {worse} target points not the one "
                "the kit keeps: compare the lengths of the links that compete for a target point."
            )
    return True, "one link per target point, the shortest: the kit's correspondence='unique'."


def _wrong_first_seen(src_idx, dst_idx, dist):
    _, first = np.unique(dst_idx, return_index=True)  # lowest source row, whatever its length
    return src_idx[first], dst_idx[first]


def _wrong_drop_shared(src_idx, dst_idx, dist):
    values, counts = np.unique(dst_idx, return_counts=True)
    keep = np.isin(dst_idx, values[counts == 1])
    return src_idx[keep], dst_idx[keep]


def _wrong_all_links(src_idx, dst_idx, dist):
    return src_idx, dst_idx


# --------------------------------------------------------------------------- 05.2 point-to-line residual
def _p2l_case():
    """Moved source points, their target points and normals, and the kit's residuals, from a synthetic room."""
    # scipy (the KD-tree): slow to import
    from ..icp import ICPConfig, ICPTarget
    from ..icp.core import _match  # scipy: slow to import
    from ..icp.synthetic import beam_angles, room_scan  # the icp package loads scipy

    rng = np.random.default_rng(52)
    angles = beam_angles(240, np.radians(240))
    target = room_scan([0.0, 0.0, 0.0], angles=angles, noise=0.005, rng=rng)
    source = room_scan([0.15, -0.05, 0.08], angles=angles, noise=0.005, rng=rng)
    moved = geo.transform_points([0.12, -0.03, 0.05], source)  # a guess near the truth
    tgt = ICPTarget(target, ordered=True)
    cfg = ICPConfig(method="p2l", correspondence="nn", max_distance=0.5)
    normals, ok = tgt.normals_for(cfg)
    m = _match(moved, tgt, cfg, normals, ok)
    return m.points, tgt.points[m.dst], normals[m.dst], m.residual


def solution_point_to_line(p, q, n):
    return np.sum(n * (p - q), axis=1)


def check_point_to_line(fn):
    p, q, n, want = _p2l_case()
    got = np.asarray(fn(p.copy(), q.copy(), n.copy()), dtype=float)
    if got.shape != want.shape:
        return False, f"return one residual per pair: shape {want.shape}, yours {got.shape}."
    if np.allclose(got, want, atol=1e-12):
        return (
            True,
            "the signed distance of each source point to its target's line, as the kit's PL-ICP uses it.",
        )
    if np.allclose(got, -want, atol=1e-12):
        return (
            False,
            "right size, wrong sign: the residual is positive where p lies on the side the normal points to.",
        )
    if np.allclose(got, np.abs(want), atol=1e-12):
        return False, "keep the sign: the Gauss–Newton step needs to know on which side of the line p lies."
    if np.allclose(got, np.linalg.norm(p - q, axis=1), atol=1e-12):
        return False, "that is the point-to-point distance |p − q|: only the part along the normal counts."
    if np.allclose(got, np.sum(n * p, axis=1), atol=1e-12):
        return False, "measure p from the target point q: the line passes through q, not through the origin."
    return False, "the residuals differ from the kit's: project the vector from q to p onto the normal n."


def _wrong_p2l_distance(p, q, n):
    return np.linalg.norm(p - q, axis=1)


def _wrong_p2l_flipped(p, q, n):
    return np.sum(n * (q - p), axis=1)


def _wrong_p2l_abs(p, q, n):
    return np.abs(np.sum(n * (p - q), axis=1))


# --------------------------------------------------------------------------- 05.3 a tighter gate
#: the scan pair of the exercise: room_loop scan PAIR + GAP onto scan PAIR (the notebook's ``pairs[6]``)
PAIR, GAP = 290, 3
#: the poor initial guess [x (m), y (m), yaw (rad)] and the two gates (metres)
GUESS = (0.15, -0.10, math.radians(8.0))
GATES = (0.3, 0.02)


@lru_cache(maxsize=1)
def gate_outcome() -> dict[float, tuple[float, float]]:
    """RMSE over inliers and translation error against the truth, both metres, for each gate of 05.3.

    Point-to-point ICP with nearest-neighbour links on the ``room_loop`` pair
    ``PAIR``, ``PAIR + GAP`` from the guess ``GUESS``.

    Returns
    -------
    dict gate → (rmse, error)
    """
    from ..icp import ICPConfig, ICPTarget, icp  # scipy: slow to import
    from ..icp.scan import scan_points  # scipy: slow to import

    rec = open_recording(data.path("bags/room_loop"))
    scans = rec.scan()
    mount = rec.tf.lookup("base_link", scans.frame_id)
    gt = rec.ground_truth
    gt_at = gt.interpolate(np.clip(scans.stamps, gt.stamps[0], gt.stamps[-1])).se2
    truth = geo.relative(gt_at[PAIR], gt_at[PAIR + GAP])
    dst = scan_points(scans, PAIR, mount=mount)
    src = scan_points(scans, PAIR + GAP, mount=mount)
    out = {}
    for gate in GATES:
        cfg = ICPConfig(method="p2p", correspondence="nn", max_distance=gate)
        r = icp(src, ICPTarget(dst, ordered=True), GUESS, cfg)
        out[gate] = (float(r.rmse), float(np.hypot(*(r.pose[:2] - truth[:2]))))
    return out


_GATE_CHOICES = {
    "A": ("lower", "closer"),
    "B": ("lower", "further"),
    "C": ("higher", "closer"),
    "D": ("higher", "further"),
}


def _gate_truth() -> tuple[str, str]:
    (rmse_wide, err_wide), (rmse_tight, err_tight) = (gate_outcome()[g] for g in GATES)
    return (
        "lower" if rmse_tight < rmse_wide else "higher",
        "closer" if err_tight < err_wide else "further",
    )


def check_gate(answer):
    choice = letter(answer, _GATE_CHOICES)
    if choice is None:
        return False, letter_hint(_GATE_CHOICES, answer)
    rmse_said, pose_said = _GATE_CHOICES[choice]
    rmse_true, pose_true = _gate_truth()
    if rmse_said != rmse_true:
        return False, (
            "look at the RMSE again: it is computed over the inliers only, the links shorter than the gate. "
            "How long can an inlier be with a 2 cm gate?"
        )
    if pose_said != pose_true:
        return False, (
            "the RMSE part is right. Now the pose: the guess is 15 cm and 8° off, so before ICP has moved, "
            "how many true partners lie within 2 cm? And can the few inliers pull the scan into place?"
        )
    return True, (
        "a small RMSE over inliers only says the links that were kept fit well; with few inliers "
        "(look at the inlier fraction) it says nothing about the pose."
    )


# --------------------------------------------------------------------------- 05.4 the basin of convergence
#: the explorer's pair of 05.4: scan BASIN_PAIR + BASIN_GAP onto scan BASIN_PAIR; guesses rotated in BASIN_STEP degrees
BASIN_PAIR, BASIN_GAP, BASIN_STEP = 200, 5, 5


@lru_cache(maxsize=1)
def basin_edge() -> int:
    """The smallest initial rotation (degrees, a multiple of ``BASIN_STEP``) from which the explorer misses the pose.

    The explorer's default controls (:data:`lego_slam.viz.icp.EXPLORER_DEFAULTS`)
    on the ``room_loop`` pair of :data:`BASIN_PAIR`, the initial guess
    ``[0, 0, yaw]``; "missed" as in the explorer's readout (further than
    :data:`~lego_slam.viz.icp.FOUND_METRES` or :data:`~lego_slam.viz.icp.FOUND_DEGREES`
    from the true pose).  180 when every rotation up to 180° finds it.
    """
    from ..icp import ICPConfig  # scipy: slow to import
    from ..icp.scan import scan_points  # scipy: slow to import
    from ..viz.icp import EXPLORER_DEFAULTS, FOUND_DEGREES, FOUND_METRES, explorer_register  # scipy: slow

    rec = open_recording(data.path("bags/room_loop"))
    scans = rec.scan()
    mount = rec.tf.lookup("base_link", scans.frame_id)
    gt = rec.ground_truth
    a, b = BASIN_PAIR, BASIN_PAIR + BASIN_GAP
    gt_at = gt.interpolate(np.clip(scans.stamps[[a, b]], gt.stamps[0], gt.stamps[-1])).se2
    truth = geo.relative(gt_at[0], gt_at[1])
    src, dst = scan_points(scans, b, mount=mount), scan_points(scans, a, mount=mount)
    d = EXPLORER_DEFAULTS
    cfg = ICPConfig(
        method=d["method"],
        correspondence=d["correspondence"],
        max_distance=d["max_distance"],
        max_iterations=d["max_iterations"],
    )
    for yaw in range(0, 181, BASIN_STEP):
        r = explorer_register(src, dst, [0.0, 0.0, math.radians(yaw)], cfg)
        off = np.hypot(*(r.pose[:2] - truth[:2]))
        turn = math.degrees(abs(geo.wrap_angle(r.pose[2] - truth[2])))
        if off > FOUND_METRES or turn > FOUND_DEGREES:
            return yaw
    return 180


def check_basin(answer):
    try:
        deg = abs(float(answer))
    except (TypeError, ValueError):
        return (
            False,
            "answer with a number of degrees, e.g. 25: the first initial rotation at which ICP misses.",
        )
    edge = basin_edge()
    if abs(deg - edge) <= BASIN_STEP:
        return True, (
            "beyond a few tens of degrees the nearest neighbours are no longer the true partners, and "
            "ICP settles in another minimum: a good initial guess (odometry) matters more than any setting."
        )
    if deg < edge:
        return False, f"at {deg:g}° ICP still finds the pose (✔ in the readout): keep dragging to the right."
    return False, f"at {deg:g}° ICP missed long ago: come back 5° at a time and look for the first ✘."


EXERCISES = [
    Exercise(
        "05.1",
        "one link per target point",
        "implement",
        check_one_to_one,
        solution_one_to_one,
        (_wrong_first_seen, _wrong_drop_shared, _wrong_all_links),
    ),
    Exercise(
        "05.2",
        "the point-to-line residual",
        "implement",
        check_point_to_line,
        solution_point_to_line,
        (_wrong_p2l_distance, _wrong_p2l_flipped, _wrong_p2l_abs),
    ),
    Exercise(
        "05.3",
        "a tighter gate, a better registration?",
        "predict",
        check_gate,
        "B",
        ("A", "C", "D"),
    ),
    Exercise(
        "05.4",
        "where does ICP stop converging?",
        "predict",
        check_basin,
        50,
        (10, 120, "A"),
    ),
]
