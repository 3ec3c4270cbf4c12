"""Simulator speed: room_loop end to end, and vectorised ray casting against a per-beam loop.

Run: ``./kit bench -k sim`` (or ``pytest -s tests/benchmarks/bench_sim.py``).
Goal: the 113 s ``room_loop`` recording simulates well under a minute, i.e.
at least 2× faster than real time on the 2-core reference machine.  The
ratio is taken on CPU time (the machine is shared, wall time depends on the
other users); wall time is printed beside it.
"""

from __future__ import annotations

import time

import numpy as np

from lego_slam.core import data
from lego_slam.sim.lidar import cast_scan
from lego_slam.sim.record import simulate, write_bag
from lego_slam.sim.world import load_world


def _clock(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def test_room_loop_faster_than_real_time(tmp_path):
    world = load_world(data.path("worlds/room.yaml"))
    sim, wall_sensors, cpu_sensors = _clock(lambda: simulate(world, "loop", 1, camera=False))
    sim, wall_all, cpu_all = _clock(lambda: simulate(world, "loop", 1, camera=True))
    _, wall_write, cpu_write = _clock(lambda: write_bag(sim, tmp_path / "room_loop"))
    duration = sim.drive.duration
    total = wall_all + wall_write
    cpu = cpu_all + cpu_write
    print(
        f"\nroom_loop: {duration:.1f} s simulated, {len(sim.scan_stamps)} scans, {len(sim.images)} frames\n"
        f"  drive + lidar + encoders + gyro: {wall_sensors:6.2f} s wall ({cpu_sensors:6.2f} s CPU)\n"
        f"  ... + camera (render + JPEG):    {wall_all:6.2f} s wall ({cpu_all:6.2f} s CPU), "
        f"{1000 * (cpu_all - cpu_sensors) / max(len(sim.images), 1):.0f} ms CPU per frame\n"
        f"  writing the bag:                 {wall_write:6.2f} s wall ({cpu_write:6.2f} s CPU)\n"
        f"  total {cpu:.1f} s CPU = {duration / cpu:.1f}x real time ({total:.1f} s wall = {duration / total:.1f}x)"
    )
    assert duration / cpu >= 2.0


def _per_beam_loop(pose, lidar, segments):
    """The textbook version: one ray, one segment at a time, in Python."""
    out = np.full(lidar.n_beams, np.inf)
    for i, a in enumerate(lidar.angles):
        ux, uy = np.cos(pose[2] + a), np.sin(pose[2] + a)
        for x0, y0, x1, y1 in segments:
            ex, ey = x1 - x0, y1 - y0
            den = ux * ey - uy * ex
            if abs(den) < 1e-12:
                continue
            wx, wy = x0 - pose[0], y0 - pose[1]
            t = (wx * ey - wy * ex) / den
            v = (wx * uy - wy * ux) / den
            if t > 1e-9 and 0 <= v <= 1 and t < out[i]:
                out[i] = t
    return np.where(out <= lidar.range_max, out, np.inf)


def test_vectorised_ray_casting_vs_per_beam_loop():
    world = load_world(data.path("worlds/room.yaml"))
    segs = world.segments(min_height=0.2)
    pose = np.array([2.4, 1.8, 0.3])
    ref, t_loop, _ = _clock(lambda: _per_beam_loop(pose, world.lidar, segs))
    n = 50
    _, t_vec, _ = _clock(lambda: [cast_scan(pose, world.lidar, segs, None) for _ in range(n)])
    fast = cast_scan(pose, world.lidar, segs, None)
    np.testing.assert_allclose(fast[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-5)
    speedup = t_loop / (t_vec / n)
    print(
        f"\nray casting, {world.lidar.n_beams} beams x {len(segs)} segments: per-beam loop {1000 * t_loop:.1f} ms, "
        f"vectorised {1000 * t_vec / n:.2f} ms per scan: {speedup:.0f}x"
    )
    assert speedup >= 20
