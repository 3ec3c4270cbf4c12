"""Occupancy-grid speed: one 681-beam URG scan into the report's 400 × 400 grid at 5 cm.

Run: ``./kit bench -k grid`` (or ``pytest -s tests/benchmarks/bench_grid.py``).
Goals: at least 500 scans per second, and at least 50× faster than a per-beam
Python loop over the textbook Bresenham, measured side by side in the same
run on CPU time (the reference machine is shared; wall time is printed too).
Both produce the same grid, which is checked first.
"""

from __future__ import annotations

import math
import time

import numpy as np

from lego_slam.core import data
from lego_slam.grid import GridSpec, LogOddsGrid, SensorModel, bresenham, logit
from lego_slam.io import open_recording


def _scan():
    """A real-sized scan: scan 500 of room_loop (681 beams) and its true laser pose."""
    from lego_slam.grid import laser_poses

    rec = open_recording(data.path("bags/room_loop"))
    scans = rec.scan()
    mount = rec.tf.lookup("base_link", scans.frame_id)
    poses, _ = laser_poses(rec.ground_truth, scans.stamps[500:501], mount)
    return scans.ranges[500].astype(float), scans.angles, poses[0], scans.range_min, scans.range_max


def _per_beam_loop(grid: LogOddsGrid, ranges, angles, pose, range_min, range_max) -> None:
    """The baseline: the same update, one beam at a time with the scalar textbook Bresenham."""
    m, spec = grid.model, grid.spec
    far = min(range_max, m.max_range or math.inf)
    clear = min(m.clear_range if m.clear_range is not None else far, far)
    start = spec.world_to_cell(pose[:2])
    free, hit = set(), set()
    for r, a in zip(ranges, angles):
        if math.isnan(r) or r < range_min or r <= 0:
            continue
        if r < far:
            length, is_hit = r, True
        elif r < range_max:
            length, is_hit = far, False
        elif clear > 0:
            length, is_hit = clear, False
        else:
            continue
        th = pose[2] + a
        end = spec.world_to_cell(np.array([pose[0] + length * math.cos(th), pose[1] + length * math.sin(th)]))
        cells = bresenham(start[0], start[1], end[0], end[1])
        for k, (cx, cy) in enumerate(cells):
            if 0 <= cx < spec.width and 0 <= cy < spec.height:
                if is_hit and k == len(cells) - 1:
                    hit.add((cy, cx))
                else:
                    free.add((cy, cx))
    lo, hi = logit(m.p_min), logit(m.p_max)
    free -= hit
    L = grid.logodds
    for cy, cx in free:
        L[cy, cx] = min(max(L[cy, cx] + m.l_miss, lo), hi)
    for cy, cx in hit:
        L[cy, cx] = min(max(L[cy, cx] + m.l_hit, lo), hi)
    grid.n_scans += 1


def _rate(fn, min_seconds: float) -> tuple[float, float]:
    n = 0
    w0, c0 = time.perf_counter(), time.process_time()
    while True:
        fn()
        n += 1
        cpu = time.process_time() - c0
        if cpu >= min_seconds and n >= 3:
            return n / cpu, n / (time.perf_counter() - w0)


def test_integrate_one_scan_rate_and_speed_up():
    ranges, angles, pose, rmin, rmax = _scan()
    assert ranges.size == 681
    spec, model = GridSpec(), SensorModel()
    assert spec.shape == (400, 400) and spec.resolution == 0.05

    # same result first
    a = LogOddsGrid(spec, model)
    b = LogOddsGrid(spec, model)
    rays = a.integrate(ranges, angles, pose, rmin, rmax)
    _per_beam_loop(b, ranges, angles, pose, rmin, rmax)
    np.testing.assert_array_equal(a.logodds, b.logodds)

    fast = LogOddsGrid(spec, model)
    slow = LogOddsGrid(spec, model)
    cpu_fast, wall_fast = _rate(lambda: fast.integrate(ranges, angles, pose, rmin, rmax), 2.0)
    cpu_slow, wall_slow = _rate(lambda: _per_beam_loop(slow, ranges, angles, pose, rmin, rmax), 2.0)
    ratio = cpu_fast / cpu_slow
    print(
        f"\none 681-beam scan ({rays.free.size + rays.hit.size} cell updates) into 400 x 400 at 5 cm:\n"
        f"  vectorised (bresenham_many + fancy-index update): {cpu_fast:7.0f} scans/s CPU ({wall_fast:.0f} wall)\n"
        f"  per-beam Python loop (textbook bresenham):        {cpu_slow:7.1f} scans/s CPU ({wall_slow:.1f} wall)\n"
        f"  speed-up {ratio:.0f}x"
    )
    assert cpu_fast >= 500
    assert ratio >= 50
