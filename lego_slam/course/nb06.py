"""Exercises of notebook 06 (occupancy grid): one Bresenham line, one log-odds update, the vanishing free space, clearing.

The checkers compare with the kit: :func:`lego_slam.grid.bresenham` (every
octant, steep and negative slopes, ties), :meth:`lego_slam.grid.LogOddsGrid.apply`
(one scan's update), a :class:`~lego_slam.grid.LogOddsGrid` that accumulates
scans ray-cast in the synthetic room of :mod:`lego_slam.icp.synthetic`, and
:func:`lego_slam.grid.build_map` on the bundled ``room_loop`` recording.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..core import data
from ..grid import (
    GridSpec,
    LogOddsGrid,
    MappingConfig,
    ScanRays,
    SensorModel,
    bresenham,
    build_map,
    logit,
    scan_poses,
    score_map,
    visible_truth,
    world_map,
)
from ..io import open_recording
from ..sim.world import load_world
from .exercise import Exercise, letter, letter_hint


# --------------------------------------------------------------------------- 06.1 one Bresenham line
def _line_cases() -> list[tuple[int, int, int, int]]:
    """Lines in all eight octants, along the axes and diagonals, ties, a single cell, and random ones."""
    octants = [(7, 3), (3, 7), (-3, 7), (-7, 3), (-7, -3), (-3, -7), (3, -7), (7, -3)]
    cases = [(0, 0, x, y) for x, y in octants]
    cases += [(2, 1, 2 + x, 1 + y) for x, y in [(5, 0), (-5, 0), (0, 4), (0, -4), (4, 4), (-4, 4), (4, -4)]]
    cases += [(0, 0, 4, 1), (0, 0, -4, -1), (0, 0, 1, 4), (3, -4, 3, -4)]  # exact half-cell ties, one cell
    rng = np.random.default_rng(61)
    ends = rng.integers(-30, 31, size=(300, 4))
    cases += [tuple(int(v) for v in row) for row in ends]
    return cases


def _nearest_cell_line(cells: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> bool:
    """Is ``cells`` a line of nearest cells: one per step of the longer axis, within half a cell of the exact line?"""
    dx, dy = x1 - x0, y1 - y0
    n = max(abs(dx), abs(dy))
    if len(cells) != n + 1 or n == 0:
        return len(cells) == n + 1 and cells[0].tolist() == [x0, y0]
    i = np.arange(n + 1)
    if abs(dx) > abs(dy):
        major_ok = np.array_equal(cells[:, 0], x0 + np.sign(dx) * i)
        off = np.abs(cells[:, 1] - (y0 + dy * (cells[:, 0] - x0) / dx))
    else:
        major_ok = np.array_equal(cells[:, 1], y0 + np.sign(dy) * i)
        off = np.abs(cells[:, 0] - (x0 + dx * (cells[:, 1] - y0) / dy))
    return bool(major_ok and np.all(off <= 0.5 + 1e-9))


def solution_line_cells(x0, y0, x1, y1):
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    steep = dy > dx
    if steep:  # step along y instead: swap the roles of the axes
        dx, dy = dy, dx
    decision = 2 * dy - dx
    x, y = x0, y0
    cells = []
    for _ in range(dx + 1):
        cells.append((x, y))
        if decision > 0:  # time to step the minor axis
            if steep:
                x += sx
            else:
                y += sy
            decision -= 2 * dx
        decision += 2 * dy
        if steep:
            y += sy
        else:
            x += sx
    return np.array(cells)


def check_line_cells(fn):
    ties = 0
    for x0, y0, x1, y1 in _line_cases():
        want = bresenham(x0, y0, x1, y1)
        line = f"({x0}, {y0}) → ({x1}, {y1})"
        got = np.asarray(fn(x0, y0, x1, y1))
        if got.ndim != 2 or got.shape[1] != 2:
            return (
                False,
                f"return the cells as a (K, 2) array of [x, y]; for {line} yours has shape {got.shape}.",
            )
        got = got.astype(int)
        if np.array_equal(got, want):
            continue
        n = len(want)
        if len(got) != n:
            longer = "y" if abs(y1 - y0) > abs(x1 - x0) else "x"
            if len(got) == n - 1:
                return False, f"{line}: {len(got)} cells, one short: both end cells belong to the line."
            if len(got) == abs(x1 - x0) + 1 and longer == "y":
                return False, (
                    f"{line} is steep ({len(got)} cells, one per column): a steep line needs one cell per "
                    "row, so step along the axis on which the line is longer."
                )
            return False, f"{line}: {len(got)} cells; count them: how many steps does the longer axis take?"
        if np.array_equal(got[::-1], want) or (
            sorted(map(tuple, got.tolist())) == sorted(map(tuple, want.tolist()))
        ):
            return (
                False,
                f"{line}: the right cells, in the wrong order: list them from the start cell to the end.",
            )
        if got[0].tolist() != [x0, y0] or got[-1].tolist() != [x1, y1]:
            return False, (
                f"{line}: your line runs from {tuple(got[0].tolist())} to {tuple(got[-1].tolist())}: "
                "check the direction of each step when x or y decreases."
            )
        if _nearest_cell_line(got, x0, y0, x1, y1):
            ties += 1  # the line passes exactly half-way between two cells: either is a nearest cell
            continue
        return (
            False,
            f"{line}: some cells are more than half a cell off the exact line: look at your decision variable.",
        )
    if ties:
        return True, (
            f"every line is right; on {ties} lines that pass exactly half-way between two cells you pick "
            "the other cell than the kit — both are nearest cells."
        )
    return True, "cell for cell the kit's bresenham, in every octant."


def _wrong_line_shallow_only(x0, y0, x1, y1):
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx, sy = (1 if x1 >= x0 else -1), (1 if y1 >= y0 else -1)
    decision, y, cells = 2 * dy - dx, y0, []
    for k in range(dx + 1):
        cells.append((x0 + sx * k, y))
        if decision > 0:
            y += sy
            decision -= 2 * dx
        decision += 2 * dy
    return np.array(cells)


def _wrong_line_always_up(x0, y0, x1, y1):
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx, sy = (1 if x1 >= x0 else -1), 1  # y always steps up
    steep = dy > dx
    if steep:
        dx, dy = dy, dx
    decision, x, y, cells = 2 * dy - dx, x0, y0, []
    for _ in range(dx + 1):
        cells.append((x, y))
        if decision > 0:
            x, y = (x + sx, y) if steep else (x, y + sy)
            decision -= 2 * dx
        decision += 2 * dy
        x, y = (x, y + sy) if steep else (x + sx, y)
    return np.array(cells)


def _wrong_line_no_end(x0, y0, x1, y1):
    return solution_line_cells(x0, y0, x1, y1)[:-1]


# --------------------------------------------------------------------------- 06.2 one log-odds update
_MODELS = (
    ("the default model", SensorModel()),
    ("SensorModel.sick_lms()", SensorModel.sick_lms()),
    ("a model with prior 0.4", SensorModel(p_prior=0.4, p_miss=0.3, p_hit=0.8)),
)


def _kit_update(logodds: np.ndarray, hit: np.ndarray, model: SensorModel) -> np.ndarray:
    """What :meth:`LogOddsGrid.apply` makes of cells ``logodds`` (N,) when the beams hit (``hit``) or cross them."""
    grid = LogOddsGrid(GridSpec(width=len(logodds), height=1), model, logodds=logodds.reshape(1, -1).copy())
    cells = np.arange(len(logodds))
    grid.apply(ScanRays(free=cells[~hit], hit=cells[hit]))
    return grid.logodds.reshape(-1).astype(float)


def _update_case(model: SensorModel) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(62)
    lo, hi = logit(model.p_min), logit(model.p_max)
    logodds = rng.uniform(lo, hi, 400)
    logodds[:40] = np.linspace(lo, lo + 0.3, 40)  # near the lower bound
    logodds[40:80] = np.linspace(hi - 0.3, hi, 40)  # near the upper bound
    logodds[80:100] = logit(model.p_prior)  # never seen
    hit = rng.random(400) < 0.5
    return logodds.astype(np.float32), hit


def solution_log_odds_update(logodds, hit, model):
    step = np.where(hit, model.l_hit, model.l_miss)
    return np.clip(logodds + step, logit(model.p_min), logit(model.p_max))


def check_log_odds_update(fn):
    for name, model in _MODELS:
        logodds, hit = _update_case(model)
        want = _kit_update(logodds, hit, model)
        got = np.asarray(fn(logodds.astype(float), hit.copy(), model), dtype=float)
        if got.shape != want.shape:
            return False, f"return one new log-odds per cell: shape {want.shape}, yours {got.shape}."
        if np.allclose(got, want, atol=1e-5):
            continue
        lo, hi = logit(model.p_min), logit(model.p_max)
        step = np.where(hit, model.l_hit, model.l_miss)
        if np.allclose(got, logodds + step, atol=1e-5):
            return False, f"{name}: some cells leave [logit(p_min), logit(p_max)]: the sums must be clamped."
        if np.allclose(
            np.clip(got, lo, hi), np.clip(logodds + np.where(hit, model.l_miss, model.l_hit), lo, hi)
        ):
            return (
                False,
                f"{name}: a hit must raise a cell's log-odds and a miss lower it; yours do the opposite.",
            )
        if name != _MODELS[0][0]:
            return False, (
                f"right for the default model, wrong for {name}: take the increments and the bounds from "
                "`model` (model.l_hit, model.l_miss, model.p_min, model.p_max), not from the numbers in the text."
            )
        return (
            False,
            f"{name}: the new log-odds differ from the kit's: a cell adds its increment, then is clamped.",
        )
    return True, "the kit's log-odds update: add the hit or miss increment, clamp."


def _wrong_update_unclamped(logodds, hit, model):
    return logodds + np.where(hit, model.l_hit, model.l_miss)


def _wrong_update_swapped(logodds, hit, model):
    return np.clip(logodds + np.where(hit, model.l_miss, model.l_hit), logit(model.p_min), logit(model.p_max))


def _wrong_update_constants(logodds, hit, model):
    return np.clip(logodds + np.where(hit, logit(0.7), logit(0.4)), logit(0.12), logit(0.97))


# --------------------------------------------------------------------------- 06.3 the vanishing free space
def report_first_mapper(ranges, angles, poses, spec, model):
    """The report's first mapper, reproduced: an occupancy grid (−1/0/100) from scans taken at laser poses."""
    for r, pose in zip(ranges, poses):
        grid = LogOddsGrid(spec, model)
        grid.integrate(r, angles, pose)
    return grid.to_occupancy()


def _mapper_case():
    """Scans ray-cast in the synthetic room (a 180° laser driving and turning), a grid holding the room."""
    from ..icp.synthetic import ROOM_SEGMENTS, beam_angles, cast_rays  # the icp package loads scipy

    angles = beam_angles(181, np.pi)
    s = np.linspace(0.0, 1.0, 16)
    poses = np.column_stack([-2.0 + 3.5 * s, -1.0 + 1.5 * s, 2 * np.pi * s])
    ranges = []
    for x, y, yaw in poses:
        d = np.column_stack([np.cos(angles + yaw), np.sin(angles + yaw)])
        ranges.append(cast_rays(ROOM_SEGMENTS, (x, y), d))
    spec = GridSpec(width=160, height=120, resolution=0.05, origin=(-3.5, -2.5, 0.0))
    model = SensorModel(occupied_thresh=0.65, free_thresh=0.45)  # one scan is enough to mark a cell
    return ranges, angles, poses, spec, model


def solution_mapper(ranges, angles, poses, spec, model):
    grid = LogOddsGrid(spec, model)  # one grid for all scans
    for r, pose in zip(ranges, poses):
        grid.integrate(r, angles, pose)
    return grid.to_occupancy()


def check_mapper(fn):
    ranges, angles, poses, spec, model = _mapper_case()
    want = solution_mapper(ranges, angles, poses, spec, model)
    got = np.asarray(fn([r.copy() for r in ranges], angles.copy(), poses.copy(), spec, model))
    if got.shape != want.shape:
        return False, f"return the occupancy grid, shape {want.shape} (rows, columns); yours is {got.shape}."
    if not np.isin(got, (-1, 0, 100)).all():
        return (
            False,
            "return the occupancy values −1 / 0 / 100, as the report's function does (to_occupancy).",
        )
    if np.array_equal(got, want):
        return True, "one grid for the whole drive: every scan adds its evidence, nothing is forgotten."
    seen = want != -1
    lost = np.count_nonzero(seen & (got == -1))
    if np.array_equal(got, report_first_mapper(ranges, angles, poses, spec, model)):
        return False, (
            f"this is still the report's map: {lost} of the {np.count_nonzero(seen)} cells the drive saw "
            "are unknown again. Which line forgets the earlier scans?"
        )
    return False, (
        f"{np.count_nonzero(got != want)} cells differ from one grid that integrates every scan "
        f"({lost} seen cells are unknown in yours)."
    )


def _wrong_mapper_reset(ranges, angles, poses, spec, model):
    grid = LogOddsGrid(spec, model)
    for r, pose in zip(ranges, poses):
        grid.reset()
        grid.integrate(r, angles, pose)
    return grid.to_occupancy()


def _wrong_mapper_logodds(ranges, angles, poses, spec, model):
    grid = LogOddsGrid(spec, model)
    for r, pose in zip(ranges, poses):
        grid.integrate(r, angles, pose)
    return grid.logodds


# --------------------------------------------------------------------------- 06.4 clearing along beams without a return
#: the clearing ranges compared (metres; None: up to the model's max_range)
CLEAR_RANGES = (0.5, None)


@lru_cache(maxsize=1)
def clearing_outcome() -> dict[float | None, float]:
    """Free-space IoU of the ``room_loop`` map (every second scan, true poses) for each of ``CLEAR_RANGES``.

    The same map and score as notebook 06: de-skewed scans, the 20 × 20 m grid,
    scored against the visible true map of the simulated room.
    """
    rec = open_recording(data.path("bags/room_loop"))
    all_scans = rec.scan()
    scans = replace(all_scans, stamps=all_scans.stamps[::2], ranges=all_scans.ranges[::2])
    mount = rec.tf.lookup("base_link", scans.frame_id)
    start, end = scan_poses(rec.ground_truth, scans, mount)
    spec = GridSpec()
    truth = world_map(load_world(data.path("worlds/room.yaml")), spec)
    truth = visible_truth(truth, spec, start[::5], SensorModel().max_range)
    out = {}
    for clear in CLEAR_RANGES:
        config = MappingConfig(model=SensorModel(clear_range=clear))
        out[clear] = score_map(
            build_map(scans, start, poses_end=end, config=config).occupancy, truth
        ).free_iou
    return out


def check_clearing(answer):
    choice = letter(answer, ("A", "B", "C"))
    if choice is None:
        return False, letter_hint(("A", "B", "C"), answer)
    iou = clearing_outcome()
    change = iou[None] - iou[0.5]
    truth = "A" if change > 0.05 else ("C" if change < -0.05 else "B")
    if choice == truth:
        return True, (
            "a beam without a return is not always open space: on a dark or grazing wall it is a dropout, "
            "and clearing along it erases the wall and frees the room behind it."
        )
    if choice == "A":
        return False, (
            "more cells get cleared, but are they free? Where can a beam that came back with no "
            "return have been pointing?"
        )
    if choice == "B":
        return False, (
            "few beams have no return, but each clears a whole line of cells: how many cells does a "
            "4 m beam cross at 5 cm per cell?"
        )
    return False, "count again: a few beams without a return, each clearing a long line of cells."


EXERCISES = [
    Exercise(
        "06.1",
        "one Bresenham line",
        "implement",
        check_line_cells,
        solution_line_cells,
        (_wrong_line_shallow_only, _wrong_line_always_up, _wrong_line_no_end),
    ),
    Exercise(
        "06.2",
        "one log-odds update",
        "implement",
        check_log_odds_update,
        solution_log_odds_update,
        (_wrong_update_unclamped, _wrong_update_swapped, _wrong_update_constants),
    ),
    Exercise(
        "06.3",
        "the vanishing free space",
        "find the bug",
        check_mapper,
        solution_mapper,
        (report_first_mapper, _wrong_mapper_reset, _wrong_mapper_logodds),
    ),
    Exercise(
        "06.4",
        "clearing along beams without a return",
        "predict",
        check_clearing,
        "C",
        ("A", "B"),
    ),
]
