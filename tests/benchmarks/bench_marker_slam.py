"""Marker SLAM benchmarks: the whole pipeline on room_spin, and the bundle adjustment's growth.

Run: ``./kit bench`` or ``/tmp/v311/bin/pytest -s tests/benchmarks/bench_marker_slam.py``.
"""

from __future__ import annotations

import time

import numpy as np

from lego_slam.camera import CameraModel
from lego_slam.core import data
from lego_slam.core.trajectory import Trajectory
from lego_slam.evaluation import ate
from lego_slam.io import open_recording
from lego_slam.marker_slam import (
    BundleConfig,
    MapperConfig,
    build_marker_map,
    localize,
    map_error,
    observe_recording,
    smooth_localization,
    true_map,
)
from lego_slam.marker_slam.synthetic import look_at, synthetic_observations
from lego_slam.sim.world import load_world


def _pipeline(max_keyframes):
    rec = open_recording(data.path("bags/room_spin"))
    t0 = time.perf_counter()
    obs = observe_recording(rec, 0.12, "DICT_4X4_100")
    t1 = time.perf_counter()
    room = BundleConfig(common_height=True, vertical=True)
    res = build_marker_map(obs, MapperConfig(bundle=room, walls=True, max_keyframes=max_keyframes))
    t2 = time.perf_counter()
    loc = smooth_localization(obs, res.map, localize(obs, res.map))  # per frame, then all frames
    t3 = time.perf_counter()
    gt = rec.ground_truth
    gtc = Trajectory.from_matrices(gt.stamps, gt.matrices @ obs.T_base_cam, frame_id="map")
    return obs, res, loc, (t1 - t0, t2 - t1, t3 - t2), ate(loc.camera_trajectory(), gtc).rmse


def test_pipeline_room_spin_frames_per_second():
    truth = true_map(load_world(data.path("worlds/room.yaml")))
    rows = []
    for step in (150, 50):
        obs, res, loc, (td, tm, tl), a_cam = _pipeline(step)
        e = map_error(res.map, truth)
        fps = obs.n_frames / (td + tm + tl)
        rows.append((step, fps, e.position_rmse, e.rotation_rmse, a_cam))
        print(
            f"max_keyframes={step}: {obs.n_frames} frames, detection+pose {td:.2f} s, mapping {tm:.2f} s "
            f"({len(res.keyframes)} keyframes, {res.bundle.nfev} evaluations), localisation {tl:.2f} s "
            f"→ {fps:.1f} frames/s; map {1000 * e.position_rmse:.1f} mm / {e.rotation_rmse:.2f}°; "
            f"{int(loc.located.sum())} frames located, camera ATE {100 * a_cam:.2f} cm"
        )
    default = rows[0]  # build_marker_map's default (max_keyframes=150); 50 keyframes: faster, ~1 cm
    assert default[2] < 0.01 and default[3] < 1.0 and default[4] <= 0.02
    assert default[1] >= 30.0, f"{default[1]:.1f} frames/s"


def test_bundle_cost_as_markers_and_frames_grow():
    world = load_world(data.path("worlds/room.yaml"))
    truth = true_map(world)
    cam = CameraModel(np.array([[611.6, 0, 322.7], [0, 610.9, 237.4], [0, 0, 1]]), np.zeros(5), 640, 480)
    print(
        "frames  markers  sightings  params  residuals  evaluations  final pass s  ms/evaluation  mapping s  error mm"
    )
    per_eval = []
    for n in (60, 120, 240, 480):
        P = []
        for t in np.linspace(0, 2 * np.pi * 1.05, n):
            pos = np.array([2.5 + 0.6 * np.cos(t), 2.0 + 0.6 * np.sin(t), 0.25])
            P.append(look_at(pos, pos + np.array([np.cos(t + 0.3), np.sin(t + 0.3), 0.0])))
        obs = synthetic_observations(truth, np.array(P), cam, rng=np.random.default_rng(n))
        t0 = time.perf_counter()
        res = build_marker_map(obs, MapperConfig(keyframe_step=1))
        secs = time.perf_counter() - t0
        b = res.bundle
        per_eval.append(1000 * b.seconds / b.nfev)
        err = map_error(res.map, truth).position_rmse
        print(f"{n:6d}  {len(res.map):7d}  {len(obs):9d}  {b.n_params:6d}  {b.n_residuals:9d}  "
              f"{b.nfev:11d}  {b.seconds:12.2f}  {per_eval[-1]:13.1f}  {secs:9.2f}  {1000 * err:8.1f}")  # fmt: skip
        assert err < 0.02
    # no goal ratio here: the figures are recorded in docs/benchmarks/marker_slam.md
    assert len(per_eval) == 4
