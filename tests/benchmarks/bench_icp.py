"""ICP speed against open3d and Listing 1, and lidar odometry against real time.

Run with ``./kit bench`` (or ``pytest -s tests/benchmarks/bench_icp.py``).
Every figure is a ratio measured in the same run on the same inputs:

* 100 scan pairs of the real ROS 1 demo bag (681-beam Hokuyo URG, recorded
  geometry): consecutive scans and scans three apart.  Each pair is
  registered by the kit (point-to-line ICP, coarse-to-fine: every fourth
  source point until the update is below 3 mm, then one Gauss–Newton step
  on all points) and by
  open3d's point-to-point ``registration_icp`` (2D points at z = 0), both
  from the same numpy arrays, with the same correspondence distance and
  iteration cap.  Time per
  pair is the best of 5 runs (robust against a busy machine), as CPU time
  (all threads; the goal is asserted on it) and as wall-clock time (open3d
  runs its correspondence search on every core, the kit on one).
  Accuracy: (a) on the recorded pairs, the inlier RMSE and fitness of both
  results measured by one evaluator on the full source scan; (b) with a
  known answer: the target scan moved by a random SE(2) offset, with 1 cm
  noise and 10 % of its beams dropped, as the source.
* Listing 1 with brute-force neighbours against the kit on 3 pairs.
* Lidar odometry over the bundled ``room_loop`` bag against its duration
  (CPU time asserted, wall-clock time printed).
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lego_slam.core import geometry as geo
from lego_slam.icp import ICPConfig, ICPTarget, icp, icp_listing1
from lego_slam.icp.scan import ranges_to_points

MAX_DISTANCE = 0.3
MAX_ITERATIONS = 30
REPEATS = 5
KIT = ICPConfig(
    method="p2l",
    correspondence="nn",
    max_distance=MAX_DISTANCE,
    max_iterations=MAX_ITERATIONS,
    eps_translation=1e-4,
    eps_rotation=1e-4,
    normal_k=11,
    coarse_stride=4,
    coarse_eps=3e-3,
    fine_iterations=1,
)


def kit_register(src: np.ndarray, dst: np.ndarray, init=None) -> np.ndarray:
    """The kit's scan matcher from raw scan points: target tree + beam normals, coarse-to-fine PL-ICP."""
    res = icp(src, ICPTarget(dst, ordered=True), init, KIT)
    return res.T


def o3d_register(src: np.ndarray, dst: np.ndarray, init=None) -> np.ndarray:
    """open3d point-to-point ICP from raw scan points (conversion included), as a 3×3 SE(2) matrix."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    a = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.column_stack([src, np.zeros(len(src))])))
    b = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.column_stack([dst, np.zeros(len(dst))])))
    T0 = np.eye(4) if init is None else geo.transform_from_se2(init)
    r = reg.registration_icp(
        a,
        b,
        MAX_DISTANCE,
        T0,
        reg.TransformationEstimationPointToPoint(),
        reg.ICPConvergenceCriteria(max_iteration=MAX_ITERATIONS),
    )
    T = np.asarray(r.transformation)
    return geo.se2_to_matrix(geo.se2_from_transform(T))


def best_time(fn, repeats: int = REPEATS, clock=time.perf_counter) -> float:
    """Best of ``repeats`` runs of ``fn`` on ``clock`` (wall clock, or ``time.process_time`` for CPU time)."""
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def quality(T: np.ndarray, src: np.ndarray, dst: np.ndarray) -> tuple[float, float]:
    """Inlier RMSE (m) and fitness (share of source points within MAX_DISTANCE) of an alignment."""
    moved = src @ T[:2, :2].T + T[:2, 2]
    d, _ = cKDTree(dst).query(moved, distance_upper_bound=MAX_DISTANCE)
    ok = np.isfinite(d)
    return float(np.sqrt(np.mean(d[ok] ** 2))), float(ok.mean())


@pytest.fixture(scope="module")
def demo_scans(shared_data):
    from lego_slam.io import open_recording

    rec = open_recording(shared_data("rosbag1/laser_scan_matcher_demo.bag"))
    s = rec.scan()
    assert s.n_beams == 681
    return [ranges_to_points(s.ranges[k], s.angles, s.range_min, s.range_max) for k in range(len(s))]


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(k, k + 1) for k in range(0, n - 3, 7)][:50] + [(k, k + 3) for k in range(3, n - 3, 7)][:50]


def test_kit_icp_vs_open3d(demo_scans):
    pytest.importorskip("open3d")
    P = demo_scans
    pairs = _pairs(len(P))
    t_kit, t_o3d, c_kit, c_o3d, q_kit, q_o3d = [], [], [], [], [], []
    for i, j in pairs:
        src, dst = P[j], P[i]
        t_kit.append(best_time(lambda src=src, dst=dst: kit_register(src, dst)))
        t_o3d.append(best_time(lambda src=src, dst=dst: o3d_register(src, dst)))
        c_kit.append(best_time(lambda src=src, dst=dst: kit_register(src, dst), clock=time.process_time))
        c_o3d.append(best_time(lambda src=src, dst=dst: o3d_register(src, dst), clock=time.process_time))
        q_kit.append(quality(kit_register(src, dst), src, dst))
        q_o3d.append(quality(o3d_register(src, dst), src, dst))
    q_kit, q_o3d = np.array(q_kit), np.array(q_o3d)

    # known answer on recorded geometry
    rng = np.random.default_rng(2024)
    e_kit, e_o3d = [], []
    for i, _ in pairs:
        dst = P[i]
        truth = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), np.deg2rad(rng.uniform(-5, 5))])
        keep = rng.random(len(dst)) > 0.1
        src = geo.transform_points(geo.inverse(truth), dst[keep]) + rng.normal(0, 0.01, (keep.sum(), 2))
        for f, out in ((kit_register, e_kit), (o3d_register, e_o3d)):
            est = geo.matrix_to_se2(f(src, dst))
            out.append([np.hypot(*(est[:2] - truth[:2])), abs(geo.wrap_angle(est[2] - truth[2]))])
    e_kit, e_o3d = np.array(e_kit), np.array(e_o3d)

    ratio = np.sum(t_kit) / np.sum(t_o3d)
    cpu_ratio = np.sum(c_kit) / np.sum(c_o3d)
    print(f"\n[icp vs open3d] {len(pairs)} pairs of the demo bag (681 beams), max distance {MAX_DISTANCE} m,")
    print(f"  cap {MAX_ITERATIONS} iterations, best of {REPEATS} runs per pair")
    print(
        f"  CPU time : kit {1e3 * np.mean(c_kit):.3f} ms/pair, open3d p2p {1e3 * np.mean(c_o3d):.3f} ms/pair "
        f"-> ratio {cpu_ratio:.3f} (goal <= 0.5)"
    )
    print(
        f"  wall time: kit {1e3 * np.mean(t_kit):.3f} ms/pair, open3d p2p {1e3 * np.mean(t_o3d):.3f} ms/pair "
        f"-> ratio {ratio:.3f} (open3d may use all {os.cpu_count()} cores, the kit uses one)"
    )
    print(
        f"  recorded pairs: inlier RMSE kit {1e3 * q_kit[:, 0].mean():.2f} mm vs open3d "
        f"{1e3 * q_o3d[:, 0].mean():.2f} mm; fitness {q_kit[:, 1].mean():.4f} vs {q_o3d[:, 1].mean():.4f}"
    )
    print(
        f"  known answer: translation error kit {1e3 * e_kit[:, 0].mean():.2f} mm vs open3d "
        f"{1e3 * e_o3d[:, 0].mean():.2f} mm; yaw {np.degrees(e_kit[:, 1]).mean():.4f} deg vs "
        f"{np.degrees(e_o3d[:, 1]).mean():.4f} deg"
    )
    assert cpu_ratio <= 0.5
    assert e_kit[:, 0].mean() <= e_o3d[:, 0].mean() and e_kit[:, 1].mean() <= e_o3d[:, 1].mean()
    assert (
        q_kit[:, 0].mean() <= q_o3d[:, 0].mean() * 1.02 and q_kit[:, 1].mean() >= q_o3d[:, 1].mean() - 0.002
    )


def test_kit_icp_vs_listing1_brute_force(demo_scans):
    P = demo_scans
    pairs = [(10, 11), (200, 203)]
    t_kit = sum(best_time(lambda i=i, j=j: kit_register(P[j], P[i])) for i, j in pairs)
    t0 = time.perf_counter()
    for i, j in pairs:
        icp_listing1(P[j], P[i], max_iterations=MAX_ITERATIONS, neighbours="brute")
    t_l1 = time.perf_counter() - t0
    print(
        f"\n[icp vs Listing 1] brute force {1e3 * t_l1 / len(pairs):.0f} ms/pair, kit {1e3 * t_kit / len(pairs):.3f} ms/pair"
    )
    print(f"  speed-up {t_l1 / t_kit:.0f}x (goal >= 10x)")
    assert t_l1 / t_kit >= 10


def test_lidar_odometry_faster_than_real_time():
    from lego_slam.core import data
    from lego_slam.icp.odometry import odometry_from_recording
    from lego_slam.io import open_recording

    rec = open_recording(data.path("bags/room_loop"))
    runs = [odometry_from_recording(rec) for _ in range(2)]
    res = min(runs, key=lambda r: r.cpu_elapsed)
    print(
        f"\n[lidar odometry] room_loop: {len(res.poses)} scans over {res.trajectory.duration:.1f} s, best of 2 runs: "
        f"CPU {res.cpu_elapsed:.2f} s -> {res.cpu_realtime_factor:.0f}x real time (goal >= 30x); "
        f"wall {res.elapsed:.2f} s -> {res.realtime_factor:.0f}x"
    )
    assert res.cpu_realtime_factor >= 30
