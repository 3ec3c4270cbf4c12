"""The whole SLAM pipeline (``lego_slam.slam.pipeline.run_slam``, what ``lego-slam slam`` runs) on real logs.

- ACES: relations metric against the published table (Kümmerle 2009, Hess 2016), mean ± std as
  published; wall time against the data's duration (Cartographer: 1,366 s in 41 s, 33x).
- Intel: relations against the GMapping-corrected log, and the map's consistency — the SLAM map
  scored against the map of the same scans at GMapping's poses.
Figures and the command: docs/benchmarks/slam.md.
"""

from __future__ import annotations

import time

import numpy as np

PUBLISHED_ACES = {
    "scan matching (Kümmerle 2009)": (0.173, 0.614, None, None),
    "RBPF / GMapping (Kümmerle 2009)": (0.060, 0.049, None, None),
    "graph mapping (Kümmerle 2009)": (0.044, 0.044, 0.4, 0.4),
    "Cartographer (Hess 2016)": (0.0375, 0.0426, 0.373, 0.469),
}


def _row(name, r):
    return f"  {name:<34} {r[0]:.4f} ± {r[1]:.4f}   " + ("—" if r[2] is None else f"{r[2]:.3f} ± {r[3]:.3f}")


def _rel(r):
    return (r.trans_mean, r.trans_std, r.rot_mean_deg, r.rot_std_deg)


def test_bench_aces_pipeline(shared_data):
    from lego_slam.evaluation import read_relations, relations_error
    from lego_slam.io import open_recording
    from lego_slam.slam.pipeline import run_slam, slam_map

    t0 = time.perf_counter()
    rec = open_recording(shared_data("carmen/aces.clf.bz2"))
    t_read = time.perf_counter() - t0
    rel = read_relations(shared_data("carmen/aces.relations"))
    run = run_slam(rec)
    t0 = time.perf_counter()
    mapped = slam_map(rec, run)
    t_map = time.perf_counter() - t0
    r = relations_error(run.trajectory, rel)
    r_lo = relations_error(run.odometry, rel)
    duration = float(run.trajectory.duration)
    wall = run.wall_time
    print(f"\nACES: {len(run.trajectory)} scans over {duration:.0f} s; {len(run.slam.keyframes)} keyframes, "
          f"{run.slam.n_loops} loop closures")  # fmt: skip
    print(f"  read {t_read:.1f} s; lidar odometry {run.elapsed['odometry']:.1f} s, pose graph "
          f"{run.elapsed['posegraph']:.1f} s: {duration / wall:.1f}x real time "
          f"(Cartographer 1366 s / 41 s = 33.3x); map {t_map:.1f} s "
          f"({mapped.grid.spec.width} x {mapped.grid.spec.height} cells)")  # fmt: skip
    print(f"  {'':<34} {'translational [m]':<20} rotational [deg]")
    print(_row("kit lidar odometry", _rel(r_lo)))
    print(_row("kit pose-graph SLAM", _rel(r)))
    for name, v in PUBLISHED_ACES.items():
        print(_row(name, v))
    assert r.n == len(rel) == 1279
    assert r.trans_mean <= 0.044 and r.rot_mean_deg <= 0.4  # at least as good as graph mapping
    assert duration / wall >= 20.0  # the issue: ACES at >= 20x real time on the 2-core machine


def test_bench_intel_against_gmapping(shared_data):
    from lego_slam.core.trajectory import Trajectory
    from lego_slam.evaluation import AssociationConfig, ate, relations_error
    from lego_slam.evaluation.reference_log import match_scans, reference_relations
    from lego_slam.grid import GridSpec, MappingConfig, SensorModel, build_map, score_map
    from lego_slam.io import open_recording
    from lego_slam.slam.pipeline import run_slam

    rec = open_recording(shared_data("carmen/intel.clf.bz2"))
    ref_scans = open_recording(shared_data("carmen/intel-corrected.log.gz")).scan()
    run = run_slam(rec)
    scans = run.scans(rec)
    # consecutive corrected scans (about 3 s apart: local accuracy) and scans 50 apart (minutes: consistency)
    rels = {
        k: reference_relations(ref_scans, scans, step=k, source=f"intel-corrected step {k}") for k in (1, 50)
    }
    r = {k: relations_error(run.trajectory, v, allow_missing=True) for k, v in rels.items()}
    r_lo = {k: relations_error(run.odometry, v, allow_missing=True) for k, v in rels.items()}
    # the SLAM trajectory in GMapping's frame (SE(2) fit over the matched scans), both maps on one grid
    idx = match_scans(ref_scans, scans)
    ok = idx >= 0
    gm = Trajectory.from_se2(scans.stamps[idx[ok]], ref_scans.poses[ok], name="GMapping")
    fit = ate(run.trajectory, gm, align="se2", association=AssociationConfig(method="nearest", max_dt=1e-3))
    slam_in_gm = fit.alignment.apply(run.trajectory).se2
    model = SensorModel.sick_lms()
    spec = GridSpec.covering(slam_in_gm[:, :2], 0.05, margin=10.0)
    sub = np.zeros(len(scans), bool)
    sub[idx[ok]] = True  # the same 910 scans for both maps
    gm_poses = np.full((len(scans), 3), np.nan)
    gm_poses[idx[ok]] = ref_scans.poses[ok]
    config = MappingConfig(spec=spec, model=model)
    m_gm = build_map(scans, gm_poses, config=config, indices=np.flatnonzero(sub)).occupancy
    m_slam = build_map(scans, slam_in_gm, config=config, indices=np.flatnonzero(sub)).occupancy
    s = score_map(m_slam, m_gm, tolerance_cells=2.0)
    print(f"\nIntel: {len(scans)} scans ({len(rec.scan()) - len(scans)} out of order dropped), "
          f"{len(run.slam.keyframes)} keyframes, {run.slam.n_loops} loop closures, "
          f"{run.trajectory.duration / run.wall_time:.1f}x real time")  # fmt: skip
    for k, v in rels.items():
        print(f"  relations against GMapping, {r[k].n} pairs of corrected scans {k} apart "
              f"(median {np.median(v.t2 - v.t1):.0f} s):")  # fmt: skip
        print(_row("kit lidar odometry", _rel(r_lo[k])))
        print(_row("kit pose-graph SLAM", _rel(r[k])))
    print(
        f"  ATE against GMapping's poses (SE(2) fit): {fit.translation.rmse:.3f} m RMSE, max {fit.translation.max:.3f} m"
    )
    print(f"  SLAM map vs the map at GMapping's poses (same 910 scans, ±2 cells): {s}")
    assert all(r[k].n >= 0.85 * len(rels[k]) for k in rels)  # the out-of-order scans cost at most 15 %
    assert r[1].trans_mean < 0.05  # locally within a few cm of GMapping
    assert r[50].trans_mean < r_lo[50].trans_mean  # over minutes, loop closing brings it closer to GMapping
    assert fit.translation.rmse < 0.15  # one map: within a cell or three of GMapping's everywhere
    assert s.occupied_precision > 0.9  # no doubled walls: the SLAM map's walls are GMapping's walls
