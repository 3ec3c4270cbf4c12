"""lego_slam.grid.groundtruth and .metrics: the true map of a world, and map scores."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.core.errors import MapError
from lego_slam.grid import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    GridSpec,
    rasterize_segments,
    score_map,
    segment_cells,
    world_map,
)


@dataclass
class TinyWorld:
    """Stand-in with the World contract: a 2 x 2 m room with a 0.4 x 0.4 m box."""

    walls: list = field(default_factory=lambda: [np.array([[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], float)])
    obstacles: list = field(
        default_factory=lambda: [np.array([[1.2, 1.2], [1.6, 1.2], [1.6, 1.6], [1.2, 1.6]])]
    )
    start: np.ndarray = field(default_factory=lambda: np.array([0.5, 0.5, 0.0]))

    def segments(self, min_height=0.0):
        rows = [np.hstack([w[:-1], w[1:]]) for w in self.walls]
        for p in self.obstacles:
            c = np.vstack([p, p[:1]])
            rows.append(np.hstack([c[:-1], c[1:]]))
        return np.vstack(rows)

    def bounds(self):
        return (0.0, 0.0, 2.0, 2.0)


SPEC = GridSpec(30, 30, 0.1, (-0.45, -0.45, 0.0))  # cell edges at -0.45 + 0.1 k: walls mid-cell


def test_segment_cells_is_the_exact_supercover():
    spec = GridSpec(20, 20, 0.1, (0.0, 0.0, 0.0))
    seg = np.array([[0.03, 0.07, 1.41, 0.66]])
    got = {tuple(c) for c in segment_cells(seg, spec)}
    t = np.linspace(0, 1, 200001)
    pts = seg[0, :2] + t[:, None] * (seg[0, 2:] - seg[0, :2])
    want = {tuple(c) for c in np.unique(np.floor(pts / 0.1).astype(int), axis=0)}
    assert got == want and len(got) > 15
    # a Bresenham line between the end cells would miss corner-touching cells
    assert len(got) > max(abs(14 - 0), abs(6 - 0)) + 1


def test_tiny_world_known_answers():
    gt = world_map(TinyWorld(), SPEC)
    occ_cells = {tuple(c) for c in np.argwhere(gt == OCCUPIED)}  # (row, col)
    # the wall x = 0 runs through column 4 (x in [-0.05, 0.05)), rows 4..24
    assert {(r, 4) for r in range(4, 25)} <= occ_cells
    assert {(4, c) for c in range(4, 25)} <= occ_cells and {(24, c) for c in range(4, 25)} <= occ_cells
    # room interior 2 x 2 m minus the walls and the box (its inside is unknown)
    assert gt[10, 10] == FREE and gt[18, 18] == UNKNOWN  # (1.4, 1.4) is inside the box
    assert gt[0, 0] == UNKNOWN and gt[29, 29] == UNKNOWN  # outside the room
    n_free = np.count_nonzero(gt == FREE)
    assert n_free == 19 * 19 - (5 * 5)  # interior rows/cols 5..23 minus the box's 5 x 5 cells
    # nothing outside the walls is free
    assert not (gt[:4] == FREE).any() and not (gt[:, 25:] == FREE).any()


def test_open_world_needs_bounds_and_bad_seeds_raise():
    seg = np.array([[0.0, 0.0, 2.0, 0.0]])
    with pytest.raises(MapError, match="not closed"):
        rasterize_segments(seg, SPEC, seed=(1.0, 1.0))
    gt = rasterize_segments(seg, SPEC, seed=(1.0, 1.0), bounds=(0.0, 0.0, 2.0, 1.0))
    assert np.count_nonzero(gt == FREE) > 0 and gt[29, 15] == UNKNOWN
    with pytest.raises(MapError, match="outside the grid"):
        rasterize_segments(seg, SPEC, seed=(10.0, 1.0))
    with pytest.raises(MapError, match="on a wall"):
        rasterize_segments(seg, SPEC, seed=(1.0, 0.0))


def test_scores_known_answers():
    gt = world_map(TinyWorld(), SPEC)
    perfect = score_map(gt, gt)
    assert perfect.occupied_precision == perfect.occupied_recall == perfect.free_iou == 1.0
    assert perfect.unknown_fraction == 0.0
    # walls shifted by one cell still count; by two cells they do not
    one = score_map(np.roll(gt, 1, axis=1), gt)
    assert one.occupied_precision == 1.0 and one.occupied_recall == 1.0
    line = np.zeros((20, 20), np.int8)
    line[:, 10] = OCCUPIED
    assert score_map(np.roll(line, 1, axis=1), line).occupied_precision == 1.0
    two = score_map(np.roll(line, 2, axis=1), line)
    assert two.occupied_precision == 0.0 and two.occupied_recall == 0.0
    # half the room unknown: unknown fraction and IoU follow
    half = gt.copy()
    free = np.argwhere(gt == FREE)
    drop = free[: len(free) // 2]
    half[drop[:, 0], drop[:, 1]] = UNKNOWN
    s = score_map(half, gt)
    assert s.unknown_fraction == pytest.approx(len(drop) / len(free))
    assert s.free_iou == pytest.approx((len(free) - len(drop)) / len(free))
    # spurious occupied cells in the middle of the room lower precision only
    noisy = gt.copy()
    noisy[12:14, 8:13] = OCCUPIED
    s = score_map(noisy, gt)
    n_occ = np.count_nonzero(gt == OCCUPIED)
    assert s.occupied_precision == pytest.approx(n_occ / (n_occ + 10)) and s.occupied_recall == 1.0
    with pytest.raises(MapError, match="differ in shape"):
        score_map(gt[:5], gt)
    assert "precision" in str(s)


def test_bundled_room_world():
    from lego_slam.sim.world import load_world

    world = load_world(data.path("worlds/room.yaml"))
    gt = world_map(world)  # the report's 20 x 20 m grid at 5 cm, centred on the map origin
    x0, y0, x1, y1 = world.bounds()
    assert (x0, y0, x1, y1) == (0.0, 0.0, 5.0, 4.0)
    n_free = np.count_nonzero(gt == FREE)
    # a 5 x 4 m room at 5 cm has 8000 cells; walls, partition and furniture take a few hundred
    assert 6800 < n_free < 8000
    # the low toolbox (12 cm) is below the lidar and not in the map, the cabinet is
    cell = GridSpec().world_to_cell(np.array([2.2, 0.25]))
    assert gt[cell[1], cell[0]] == FREE
    cab = GridSpec().world_to_cell(np.array([4.6, 0.01 + 0.43]))
    assert gt[cab[1], cab[0]] == OCCUPIED
    assert np.all(gt[:, :190] == UNKNOWN)  # x < -0.5 m is outside the room


def test_visible_truth_hides_what_the_robot_cannot_see():
    from lego_slam.grid import visible_truth

    gt = world_map(TinyWorld(), SPEC)
    vis = visible_truth(gt, SPEC, np.array([[0.5, 0.5]]), max_range=3.0)
    assert np.all((vis == OCCUPIED) == (gt == OCCUPIED))
    at = lambda x, y: vis[tuple(SPEC.world_to_cell(np.array([x, y]))[::-1])]  # noqa: E731
    assert at(0.5, 1.8) == FREE and at(1.8, 0.5) == FREE
    assert at(1.85, 1.85) == UNKNOWN  # in the box's shadow
    # out of range: a viewpoint sees only up to max_range
    near = visible_truth(gt, SPEC, np.array([[0.3, 0.3]]), max_range=0.5)
    assert np.count_nonzero(near == FREE) < np.count_nonzero(gt == FREE) / 5
    s = score_map(gt, vis)
    assert s.n_true_surface < s.n_true_occupied and s.occupied_recall == 1.0
