"""lego_slam.grid: Bresenham (scalar = textbook, vectorised = scalar), the grid and its sensor model."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from lego_slam.core.errors import MapError
from lego_slam.grid import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    GridSpec,
    LogOddsGrid,
    MappingConfig,
    SensorModel,
    beam_poses,
    bresenham,
    bresenham_many,
    build_map,
    logit,
    scan_poses,
    threshold_map,
)
from lego_slam.io.types import ScanStream

# ---------------------------------------------------------------- Bresenham known answers

# One line per octant, no exact half-way cases: every variant of the textbook
# algorithm agrees, and each cell is the exact line rounded to the nearest cell.
OCTANTS = {
    (5, 2): [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2), (5, 2)],
    (2, 5): [(0, 0), (0, 1), (1, 2), (1, 3), (2, 4), (2, 5)],
    (-2, 5): [(0, 0), (0, 1), (-1, 2), (-1, 3), (-2, 4), (-2, 5)],
    (-5, 2): [(0, 0), (-1, 0), (-2, 1), (-3, 1), (-4, 2), (-5, 2)],
    (-5, -2): [(0, 0), (-1, 0), (-2, -1), (-3, -1), (-4, -2), (-5, -2)],
    (-2, -5): [(0, 0), (0, -1), (-1, -2), (-1, -3), (-2, -4), (-2, -5)],
    (2, -5): [(0, 0), (0, -1), (1, -2), (1, -3), (2, -4), (2, -5)],
    (5, -2): [(0, 0), (1, 0), (2, -1), (3, -1), (4, -2), (5, -2)],
}


@pytest.mark.parametrize("end", list(OCTANTS))
def test_bresenham_octants_known_answers(end):
    assert bresenham(0, 0, *end).tolist() == [list(c) for c in OCTANTS[end]]
    # shifted start: same shape
    got = bresenham(3, -7, 3 + end[0], -7 + end[1]) - [3, -7]
    assert got.tolist() == [list(c) for c in OCTANTS[end]]


def test_bresenham_ties_follow_the_textbook_loop():
    # Hand-traced: D starts at 2*dy - dx = 0, the minor axis steps only when D > 0,
    # and the loop always runs left to right (shallow) / bottom to top (steep).
    assert bresenham(0, 0, 4, 2).tolist() == [[0, 0], [1, 0], [2, 1], [3, 1], [4, 2]]
    assert bresenham(4, 2, 0, 0).tolist() == [[4, 2], [3, 1], [2, 1], [1, 0], [0, 0]]
    assert bresenham(0, 0, -4, 2).tolist() == [[0, 0], [-1, 1], [-2, 1], [-3, 2], [-4, 2]]
    assert bresenham(0, 0, 2, 4).tolist() == [[0, 0], [0, 1], [1, 2], [1, 3], [2, 4]]


def test_bresenham_axes_diagonals_and_points():
    assert bresenham(2, 3, 2, 3).tolist() == [[2, 3]]
    assert bresenham(0, 0, 3, 0).tolist() == [[0, 0], [1, 0], [2, 0], [3, 0]]
    assert bresenham(0, 0, -3, 0).tolist() == [[0, 0], [-1, 0], [-2, 0], [-3, 0]]
    assert bresenham(0, 0, 0, 3).tolist() == [[0, 0], [0, 1], [0, 2], [0, 3]]
    assert bresenham(0, 0, -3, -3).tolist() == [[0, 0], [-1, -1], [-2, -2], [-3, -3]]
    assert bresenham(0, 0, 3, -3).tolist() == [[0, 0], [1, -1], [2, -2], [3, -3]]


def test_bresenham_is_the_nearest_cell_rounding_when_there_is_no_tie():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(400):
        x0, y0, x1, y1 = (int(v) for v in rng.integers(-60, 60, 4))
        dx, dy = x1 - x0, y1 - y0
        n = max(abs(dx), abs(dy))
        if n == 0:
            continue
        shallow = abs(dy) < abs(dx)
        exact = [Fraction(t * (dy if shallow else dx), n) for t in range(n + 1)]
        if any(f.denominator == 2 for f in exact):
            continue  # a tie: the rounding direction is a convention
        cells = bresenham(x0, y0, x1, y1)
        step = np.sign(dx if shallow else dy)
        for t, (c, f) in enumerate(zip(cells, exact)):
            major, minor = (c[0] - x0, c[1] - y0) if shallow else (c[1] - y0, c[0] - x0)
            assert major == step * t
            assert minor == round(f)
        checked += 1
    assert checked > 200


@pytest.mark.slow
def test_vectorised_equals_scalar_all_octants():
    rng = np.random.default_rng(1)
    for _ in range(30):
        x0, y0 = (int(v) for v in rng.integers(-50, 50, 2))
        ends = rng.integers(-400, 400, size=(64, 2))
        x, y, line = bresenham_many(x0, y0, ends[:, 0], ends[:, 1])
        assert np.all(np.diff(line) >= 0)
        for j, (x1, y1) in enumerate(ends):
            ref = bresenham(x0, y0, int(x1), int(y1))
            np.testing.assert_array_equal(np.c_[x[line == j], y[line == j]], ref)
    # per-line starts, long lines (exactness of the float closed form) and degenerate lines
    starts = rng.integers(-3000, 3000, size=(200, 2))
    ends = starts + rng.integers(-2500, 2500, size=(200, 2))
    ends[:5] = starts[:5]
    x, y, line = bresenham_many(starts[:, 0], starts[:, 1], ends[:, 0], ends[:, 1])
    for j in range(len(starts)):
        ref = bresenham(*starts[j], *ends[j])
        np.testing.assert_array_equal(np.c_[x[line == j], y[line == j]], ref)


def test_vectorised_integer_fallback_is_identical(monkeypatch):
    import importlib

    mod = importlib.import_module("lego_slam.grid.bresenham")
    rng = np.random.default_rng(5)
    ends = rng.integers(-900, 900, size=(100, 2))
    fast = bresenham_many(7, -3, ends[:, 0], ends[:, 1])
    monkeypatch.setattr(mod, "_FLOAT_EXACT_LIMIT", 0)
    exact = bresenham_many(7, -3, ends[:, 0], ends[:, 1])
    for a, b in zip(fast, exact):
        np.testing.assert_array_equal(a, b)
    x, y, line = exact
    for j in range(0, 100, 7):
        np.testing.assert_array_equal(np.c_[x[line == j], y[line == j]], bresenham(7, -3, *ends[j]))


# ---------------------------------------------------------------- grid geometry


def test_defaults_match_the_report():
    spec = GridSpec()
    assert (spec.width, spec.height, spec.resolution) == (400, 400, 0.05)
    assert spec.origin == (-10.0, -10.0, 0.0) and spec.frame_id == "map"
    assert spec.extent == (-10.0, 10.0, -10.0, 10.0)
    assert GridSpec.centred((20, 20), 0.05) == spec
    g = LogOddsGrid()
    assert g.logodds.shape == (400, 400)
    assert np.all(g.to_occupancy() == UNKNOWN)


def test_cell_layout_is_row_major_from_the_origin():
    spec = GridSpec(10, 6, 0.5, (1.0, 2.0, 0.0))
    assert spec.shape == (6, 10)
    # +x → columns, +y → rows
    assert spec.world_to_cell(np.array([1.0 + 3 * 0.5 + 0.1, 2.0 + 4 * 0.5 + 0.1])).tolist() == [3, 4]
    np.testing.assert_allclose(spec.cell_to_world(np.array([3, 4])), [2.75, 4.25])
    # a rotated origin: the grid's x axis points along world +y
    rot = GridSpec(10, 6, 0.5, (1.0, 2.0, np.pi / 2))
    assert rot.world_to_cell(np.array([1.0 - 0.1, 2.0 + 1.1])).tolist() == [2, 0]
    np.testing.assert_allclose(rot.world_to_grid(rot.cell_to_world(np.array([7, 5]))), [7.5, 5.5])


def test_covering_snaps_and_contains():
    spec = GridSpec.covering(np.array([[-3.2, 1.1], [7.9, 12.4]]), 0.05, margin=1.0)
    assert spec.origin[:2] == (-5.0, 0.0)
    x0, x1, y0, y1 = spec.extent
    assert x0 <= -4.2 and x1 >= 8.9 and y0 <= 0.1 and y1 >= 13.4


# ---------------------------------------------------------------- sensor model

SPEC = GridSpec(40, 40, 0.1, (-2.0, -2.0, 0.0))


def _one_beam_grid(**model):
    return LogOddsGrid(SPEC, SensorModel(**model))


def test_single_beam_known_cells_and_log_odds():
    g = _one_beam_grid()
    # laser at the centre of cell (20, 20), beam along +x, 1.0 m → ends in cell (30, 20)
    g.integrate(np.array([1.0]), np.array([0.0]), np.array([0.05, 0.05, 0.0]), 0.0, 5.0)
    l0 = logit(0.5)
    row = g.logodds[20]
    np.testing.assert_allclose(row[20:30], logit(0.4), rtol=1e-6)
    np.testing.assert_allclose(row[30], logit(0.7), rtol=1e-6)
    assert np.all(row[31:] == l0) and np.all(row[:20] == l0)
    assert np.count_nonzero(g.logodds != l0) == 11
    # one miss (p = 0.4) is not yet "free" (free_thresh 0.35), one hit (0.7) not yet occupied (0.8)
    assert g.to_occupancy()[20, 25] == UNKNOWN and g.to_occupancy()[20, 30] == UNKNOWN
    g.integrate(np.array([1.0]), np.array([0.0]), np.array([0.05, 0.05, 0.0]), 0.0, 5.0)
    assert g.to_occupancy()[20, 25] == FREE and g.to_occupancy()[20, 30] == OCCUPIED
    assert g.to_occupancy()[20, 31] == UNKNOWN
    p = g.probability()
    assert p[20, 25] == pytest.approx(1 / (1 + (0.6 / 0.4) ** 2))


def test_each_cell_changes_once_per_scan_and_hits_win():
    g = _one_beam_grid()
    # 50 beams through nearly the same cells, ending at the same wall cell
    a = np.linspace(-0.001, 0.001, 50)
    g.integrate(np.full(50, 1.0), a, np.array([0.05, 0.05, 0.0]), 0.0, 5.0)
    np.testing.assert_allclose(g.logodds[20, 25], logit(0.4), rtol=1e-6)
    np.testing.assert_allclose(g.logodds[20, 30], logit(0.7), rtol=1e-6)
    # a beam ending in a cell another beam passes through: the cell is a hit
    g = _one_beam_grid()
    g.integrate(np.array([2.0, 0.5]), np.array([0.0, 0.0]), np.array([0.05, 0.05, 0.0]), 0.0, 5.0)
    np.testing.assert_allclose(g.logodds[20, 25], logit(0.7), rtol=1e-6)
    np.testing.assert_allclose(g.logodds[20, 24], logit(0.4), rtol=1e-6)


def test_clamping():
    g = _one_beam_grid(p_min=0.2, p_max=0.9)
    for _ in range(30):
        g.integrate(np.array([1.0]), np.array([0.0]), np.array([0.05, 0.05, 0.0]), 0.0, 5.0)
    assert g.logodds[20, 30] == pytest.approx(logit(0.9), rel=1e-6)
    assert g.logodds[20, 25] == pytest.approx(logit(0.2), rel=1e-6)


def test_no_return_clears_without_a_hit_and_invalid_beams_are_ignored():
    g = _one_beam_grid(clear_range=1.0)
    pose = np.array([0.05, 0.05, 0.0])
    ranges = np.array([np.inf, 5.0, np.nan, 0.0, 0.01, -np.inf])
    angles = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2, 0.3, 0.6])
    g.integrate(ranges, angles, pose, 0.02, 5.0)
    l0 = logit(0.5)
    # +inf along +x and range_max (5.0) along +y: cleared for 1.0 m (10 cells + the end cell), no hit
    np.testing.assert_allclose(g.logodds[20, 20:31], logit(0.4), rtol=1e-6)
    np.testing.assert_allclose(g.logodds[20:31, 20], logit(0.4), rtol=1e-6)
    assert g.logodds.max() == pytest.approx(l0)
    assert np.count_nonzero(g.logodds != l0) == 21
    # max_range: a valid return beyond max_range clears up to max_range, without a hit
    g = _one_beam_grid(max_range=0.5)
    g.integrate(np.array([1.0]), np.array([0.0]), pose, 0.0, 5.0)
    assert g.logodds.max() == pytest.approx(l0)
    assert np.count_nonzero(g.logodds != l0) == 6
    # clear_range = 0 switches clearing off
    g = _one_beam_grid(clear_range=0.0)
    with pytest.raises(MapError, match="no usable beam"):
        g.integrate(np.array([np.inf]), np.array([0.0]), pose, 0.0, 5.0)


@pytest.mark.parametrize(
    "ranges, pose, match",
    [
        (np.full(5, np.nan), [0.0, 0.0, 0.0], "no usable beam"),
        (np.full(5, 1.0), [np.nan, 0.0, 0.0], "finite"),
        (np.full(5, 1.0), [0.0, 0.0, np.inf], "finite"),
        (np.full(5, 1.0), [5.0, 0.0, 0.0], "outside the grid"),
        (np.full(4, 1.0), [0.0, 0.0, 0.0], "4 ranges but 5"),
    ],
)
def test_bad_input_raises_and_leaves_the_grid_unchanged(ranges, pose, match):
    g = _one_beam_grid()
    g.integrate(np.full(5, 1.0), np.linspace(-1, 1, 5), np.array([0.0, 0.0, 0.3]), 0.0, 5.0)
    before, n = g.logodds.copy(), g.n_scans
    with pytest.raises(MapError, match=match):
        g.integrate(ranges, np.linspace(-1, 1, 5), np.array(pose), 0.0, 5.0)
    np.testing.assert_array_equal(g.logodds, before)
    assert g.n_scans == n and g.spec == SPEC


def test_beams_leaving_the_grid_are_cut_at_its_edge():
    g = _one_beam_grid()
    g.integrate(np.array([3.0]), np.array([0.0]), np.array([0.05, 0.05, 0.0]), 0.0, 5.0)
    np.testing.assert_allclose(g.logodds[20, 20:40], logit(0.4), rtol=1e-6)
    assert g.logodds.max() == pytest.approx(logit(0.5))  # the end lies outside: no hit


def test_absurd_ranges_without_limits_stay_cheap_and_safe():
    g = LogOddsGrid(SPEC, SensorModel(max_range=None, clear_range=0.0))
    pose = np.array([0.05, 0.05, 0.0])
    rays = g.integrate(np.array([1e9, 1.0]), np.array([0.0, np.pi / 2]), pose, 0.0, np.inf)
    assert rays.hit.size == 1 and rays.free.size == 20 + 10  # +x to the edge, +y up to the hit
    np.testing.assert_allclose(g.logodds[20, 20:40], logit(0.4), rtol=1e-6)
    grow = LogOddsGrid(SPEC, SensorModel(max_range=None), auto_grow=True)
    with pytest.raises(MapError, match="finite range limit"):
        grow.integrate(np.array([1e9]), np.array([0.0]), pose, 0.0, np.inf)
    assert grow.spec == SPEC


def test_auto_grow_keeps_old_cells_in_place():
    g = LogOddsGrid(SPEC, SensorModel(), auto_grow=True, grow_step=1.0)
    pose = np.array([0.05, 0.05, 0.0])
    g.integrate(np.array([1.0]), np.array([0.0]), pose, 0.0, 5.0)
    before = g.logodds.copy()
    g.integrate(np.array([1.0]), np.array([np.pi]), np.array([-1.95, 0.05, 0.0]), 0.0, 5.0)
    assert g.spec.width == 50 and g.spec.height == 40
    assert g.spec.origin == pytest.approx((-3.0, -2.0, 0.0))
    # the old cells moved by exactly 10 columns; the new beam starts in old column 0
    np.testing.assert_array_equal(g.logodds[:, 11:], before[:, 1:])
    hit = g.spec.world_to_cell(np.array([-2.95, 0.05]))
    assert hit.tolist() == [0, 20]
    assert g.logodds[20, 0] == pytest.approx(logit(0.7))
    np.testing.assert_allclose(g.logodds[20, 1:11], logit(0.4), rtol=1e-6)


# ---------------------------------------------------------------- the report's story, on a tiny world


def _box_scan(pose, angles, half=(1.5, 1.0), range_max=5.0):
    """Ranges from ``pose`` to the walls of the box [-hx, hx] x [-hy, hy] (an in-test world)."""
    th = pose[2] + angles
    c, s = np.cos(th), np.sin(th)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (half[0] - pose[0]) / c, (-half[0] - pose[0]) / c)
        ty = np.where(s > 0, (half[1] - pose[1]) / s, (-half[1] - pose[1]) / s)
    r = np.minimum(np.abs(tx), np.abs(ty))
    return np.where(r < range_max, r, np.inf)


def _box_recording(n=40):
    angles = np.linspace(-2.0, 2.0, 181)
    t = np.linspace(0, 1, n)
    poses = np.c_[-1.0 + 2.0 * t, 0.2 * np.sin(6 * t), np.pi * t]
    ranges = np.array([_box_scan(p, angles) for p in poses], dtype=np.float32)
    scans = ScanStream(stamps=t * 10, ranges=ranges, angles=angles, range_min=0.02, range_max=5.0)
    return scans, poses


def test_accumulate_keeps_free_space_rebuild_loses_it():
    scans, poses = _box_recording()
    spec = GridSpec(80, 60, 0.05, (-2.0, -1.5, 0.0))
    acc = build_map(scans, poses, config=MappingConfig(spec=spec, history_every=10))
    reb = build_map(scans, poses, config=MappingConfig(spec=spec, strategy="rebuild", history_every=10))
    assert len(reb.history) == 4
    last = build_map(scans, poses, config=MappingConfig(spec=spec), indices=[len(scans) - 1])
    assert acc.integrated.all() and len(acc.history) == 4
    # rebuilt map == a map of the last scan alone
    np.testing.assert_array_equal(reb.occupancy, last.occupancy)
    n_acc = np.count_nonzero(acc.occupancy == FREE)
    n_reb = np.count_nonzero(reb.occupancy == FREE)
    inside = 2.9 * 1.9 / 0.05**2
    assert n_acc > 0.9 * inside and n_reb < 0.1 * n_acc
    # free space grows monotonically while accumulating
    counts = [np.count_nonzero(h == FREE) for _, h in acc.history]
    assert counts == sorted(counts)


def test_threshold_free_space_leaks_behind_walls():
    scans, poses = _box_recording()
    spec = GridSpec(120, 100, 0.05, (-3.0, -2.5, 0.0))
    thr = threshold_map(scans, poses, spec=spec, radius=2.5)
    ray = build_map(scans, poses, config=MappingConfig(spec=spec)).occupancy
    c = spec.cell_to_world(np.stack(np.meshgrid(np.arange(spec.width), np.arange(spec.height)), -1))
    outside = (np.abs(c[..., 0]) > 1.6) | (np.abs(c[..., 1]) > 1.1)
    assert np.count_nonzero((thr == FREE) & outside) > 500
    assert np.count_nonzero((ray == FREE) & outside) == 0
    # both see the walls
    assert np.count_nonzero(thr == OCCUPIED) > 100 and np.count_nonzero(ray == OCCUPIED) > 100


def test_build_map_skips_and_counts_bad_scans():
    scans, poses = _box_recording(10)
    poses = poses.copy()
    poses[2] = np.nan
    scans.ranges[5] = np.nan
    poses[7, :2] = [50.0, 0.0]
    res = build_map(scans, poses, config=MappingConfig(spec=GridSpec(80, 60, 0.05, (-2.0, -1.5, 0.0))))
    assert res.skipped == {"no pose": 1, "no usable beam": 1, "laser outside the grid": 1}
    assert res.integrated.sum() == 7 and res.grid.n_scans == 7
    with pytest.raises(MapError, match="one laser pose"):
        build_map(scans, poses[:5])
    with pytest.raises(MapError, match="strategy"):
        build_map(scans, poses, config=MappingConfig(strategy="magic"))


def test_beam_poses_interpolate_at_constant_velocity():
    bp = beam_poses(np.array([0.0, 0.0, 3.0]), np.array([1.0, 2.0, -3.0]), 5)
    np.testing.assert_allclose(bp[:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(bp[:, 1], [0, 0.5, 1.0, 1.5, 2.0])
    # the short way round through ±pi
    d = (2 * np.pi - 6.0) / 4
    np.testing.assert_allclose(np.unwrap(bp[:, 2]), 3.0 + d * np.arange(5), atol=1e-12)


@pytest.mark.slow
def test_deskewing_a_turning_scan_sharpens_the_walls():
    from lego_slam.core.trajectory import Trajectory
    from lego_slam.grid import score_map
    from lego_slam.grid.groundtruth import rasterize_segments

    angles = np.linspace(-2.0, 2.0, 681)
    dt = 1e-4  # 68 ms sweep, like the URG-04LX
    t_traj = np.linspace(0.0, 10.0, 1001)
    traj = Trajectory.from_se2(
        t_traj, np.c_[0.3 * np.cos(0.2 * t_traj), 0.2 * np.sin(0.2 * t_traj), 1.5 * t_traj]
    )
    stamps = np.arange(0.0, 9.0, 0.1)
    ranges = []
    for t0 in stamps:
        per_beam = traj.interpolate(t0 + dt * np.arange(angles.size)).se2
        ranges.append([_box_scan(p, a[None])[0] for p, a in zip(per_beam, angles)])
    scans = ScanStream(
        stamps=stamps, ranges=np.array(ranges, np.float32), angles=angles, range_min=0.02, range_max=5.0,
        time_increment=dt,
    )  # fmt: skip
    start, end = scan_poses(traj, scans)
    assert end is not None
    np.testing.assert_allclose(end, traj.interpolate(stamps + 680 * dt).se2, atol=1e-9)
    spec = GridSpec(80, 60, 0.05, (-2.0, -1.5, 0.0))
    box = np.array([[-1.5, -1, 1.5, -1], [1.5, -1, 1.5, 1], [1.5, 1, -1.5, 1], [-1.5, 1, -1.5, -1]])
    truth = rasterize_segments(box, spec, seed=(0.0, 0.0))
    config = MappingConfig(spec=spec)
    sharp = score_map(build_map(scans, start, poses_end=end, config=config).occupancy, truth)
    smeared = score_map(build_map(scans, start, config=config).occupancy, truth)
    assert sharp.occupied_precision > 0.97 and sharp.occupied_recall > 0.97
    assert smeared.occupied_precision < 0.95 and smeared.n_occupied > 1.2 * sharp.n_occupied


def test_sensor_model_presets_and_validation():
    m = SensorModel()
    assert (m.p_hit, m.p_miss, m.occupied_thresh, m.free_thresh, m.max_range, m.clear_range) == (
        0.7, 0.4, 0.8, 0.35, 4.0, 0.5,
    )  # fmt: skip
    assert m.l_hit == pytest.approx(np.log(0.7 / 0.3)) and m.l_miss == pytest.approx(np.log(0.4 / 0.6))
    s = SensorModel.sick_lms(clear_range=0.0)
    assert s.p_hit == 0.9 and s.max_range is None and s.clear_range == 0.0
    with pytest.raises(MapError, match="p_miss < p_prior < p_hit"):
        SensorModel(p_hit=0.4)
    with pytest.raises(MapError, match="between 0 and 1"):
        SensorModel(p_max=1.0)
    with pytest.raises(MapError, match="free_thresh < occupied_thresh"):
        SensorModel(free_thresh=0.9)
    with pytest.raises(MapError, match="resolution"):
        GridSpec(resolution=0.0)
