"""Occupancy grids on real and bundled data: the simulated room (room_loop) and the Intel lab (CARMEN)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.core import data
from lego_slam.core.trajectory import Trajectory, write_tum
from lego_slam.grid import (
    GridSpec,
    MappingConfig,
    SensorModel,
    anchor_start,
    build_map,
    endpoint_hit_fraction,
    load_map,
    save_map,
    scan_poses,
    score_map,
    visible_truth,
    world_map,
)
from lego_slam.io import open_recording


@pytest.fixture(scope="module")
def room():
    from lego_slam.sim.world import load_world

    rec = open_recording(data.path("bags/room_loop"))
    scans = rec.scan()
    mount = rec.tf.lookup("base_link", scans.frame_id)
    start, _ = scan_poses(rec.ground_truth, scans, mount)
    truth = world_map(load_world(data.path("worlds/room.yaml")))
    truth = visible_truth(truth, GridSpec(), start[::5], SensorModel().max_range)
    return rec, scans, mount, truth


@pytest.mark.slow
def test_room_loop_ground_truth_poses(room):
    rec, scans, mount, truth = room
    start, end = scan_poses(rec.ground_truth, scans, mount)
    result = build_map(scans, start, poses_end=end)
    assert result.integrated.all() and result.grid.spec == GridSpec()
    s = score_map(result.occupancy, truth)
    assert s.occupied_precision >= 0.95 and s.occupied_recall >= 0.95
    assert s.free_iou > 0.95 and s.unknown_fraction < 0.02
    # without de-skewing the turning robot smears the walls
    smeared = score_map(build_map(scans, start).occupancy, truth)
    assert smeared.occupied_precision < s.occupied_precision - 0.03


@pytest.mark.slow
def test_room_loop_icp_beats_wheel_odometry(room):
    from lego_slam.icp.odometry import lidar_odometry, odom_at

    rec, scans, mount, truth = room
    sub = replace(scans, stamps=scans.stamps[::3], ranges=scans.ranges[::3])  # ICP at 3.3 Hz keeps this fast
    odom = rec.odom()
    icp = lidar_odometry(sub, odom_poses=odom_at(odom, sub.stamps), mount=mount).trajectory
    wheel = Trajectory.from_se2(odom.stamps, odom.poses, frame_id=odom.frame_id)
    scores = {}
    for name, traj in (("icp", icp), ("odom", wheel)):
        start, end = scan_poses(anchor_start(traj, rec.ground_truth), sub, mount)
        scores[name] = score_map(build_map(sub, start, poses_end=end).occupancy, truth)
    assert scores["icp"].occupied_precision > scores["odom"].occupied_precision + 0.2
    assert scores["icp"].free_iou > scores["odom"].free_iou + 0.05
    assert scores["odom"].occupied_precision < 0.6  # wheel odometry drifts: the walls come out doubled


@pytest.mark.slow
def test_room_loop_rebuild_loses_free_space(room):
    rec, scans, mount, truth = room
    start, end = scan_poses(rec.ground_truth, scans, mount)
    keep = np.arange(0, len(scans), 4)
    single = SensorModel(occupied_thresh=0.65, free_thresh=0.45)  # one scan is enough to mark a cell
    accumulate = MappingConfig(model=single, history_every=20)
    acc = build_map(scans, start, poses_end=end, config=accumulate, indices=keep)
    reb = build_map(scans, start, poses_end=end, config=replace(accumulate, strategy="rebuild"), indices=keep)
    assert len(acc.history) == len(reb.history) == len(keep) // 20
    unknown_reb = [score_map(h, truth).unknown_fraction for _, h in reb.history]
    unknown_acc = [score_map(h, truth).unknown_fraction for _, h in acc.history]
    assert np.mean(unknown_reb) > 0.25 and max(unknown_reb) > 0.6
    assert unknown_acc[-1] < 0.02 and np.diff(unknown_acc).max() < 0.005  # (a cell next to a wall may flip)


@pytest.mark.slow
def test_intel_lab_corrected_poses(shared_data, tmp_path):
    rec = open_recording(shared_data("carmen/intel-corrected.log.gz"))
    scans = rec.scan("FLASER")
    assert len(scans) == 910 and scans.poses is not None
    spec = GridSpec.covering(scans.poses[:, :2], 0.05, margin=10.0)
    assert spec.width * spec.resolution > 25 and spec.height * spec.resolution > 25  # bigger than 20 x 20 m
    result = build_map(scans, scans.poses, config=MappingConfig(spec=spec, model=SensorModel.sick_lms()))
    occ = result.occupancy
    frac = endpoint_hit_fraction(occ, spec, scans, scans.poses)
    assert frac >= 0.90
    # the same beams from poses 20 cm off land on walls far less often
    shifted = scans.poses + [0.2, 0.0, 0.0]
    assert endpoint_hit_fraction(occ, spec, replace(scans, range_min=0.0), shifted) < frac - 0.3
    # written files load back identically
    y, _ = save_map(tmp_path / "intel.yaml", occ, spec)
    back, spec2, _ = load_map(y)
    np.testing.assert_array_equal(back, occ)
    assert spec2 == spec
    # growing on demand from the default 20 x 20 m grid gives the same walls where both grids exist
    grown = build_map(scans, scans.poses, config=MappingConfig(model=SensorModel.sick_lms(), auto_grow=True))
    g = grown.grid.spec
    assert g.width > 400 and g.height > 400
    frac2 = endpoint_hit_fraction(grown.occupancy, g, scans, scans.poses)
    assert frac2 == pytest.approx(frac, abs=0.01)


@pytest.mark.slow
def test_cli_map_ground_truth_with_score_and_bag(tmp_path, capsys):
    out = tmp_path / "maps" / "room.yaml"
    code = main(
        [
            "map",
            str(data.path("bags/room_loop")),
            "--poses",
            "ground-truth",
            "--out",
            str(out),
            "--world",
            str(data.path("worlds/room.yaml")),
            "--bag",
            str(tmp_path / "mapbag"),
            "--quiet",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "1131 of 1131 scans (ground truth)" in text and "400 x 400 cells" in text
    precision = float(text.split("occupied precision ")[1].split(",")[0])
    precision_line = precision
    assert precision >= 0.95
    occ, spec, meta = load_map(out)
    assert spec == GridSpec() and meta.image == out.with_suffix(".pgm")
    assert (occ == 100).sum() > 300 and (occ == 0).sum() > 6000
    assert (tmp_path / "mapbag" / "metadata.yaml").exists()
    import yaml

    params = yaml.safe_load((out.parent / "room.params.yaml").read_text())
    assert params["scans"]["integrated"] == 1131 and params["deskewed"] is True
    assert params["sensor_model"]["max_range"] == 4.0 and params["score"][
        "occupied_precision"
    ] == pytest.approx(precision_line, abs=5e-4)
    assert sorted(p.name for p in out.parent.iterdir()) == ["room.params.yaml", "room.pgm", "room.yaml"]


@pytest.mark.slow
def test_cli_map_tum_poses_and_errors(tmp_path, capsys):
    rec = open_recording(data.path("bags/room_loop"))
    gt = rec.ground_truth
    write_tum(tmp_path / "gt.tum", gt)
    out = tmp_path / "tum.yaml"
    assert (
        main(
            [
                "map",
                str(data.path("bags/room_loop")),
                "--poses",
                str(tmp_path / "gt.tum"),
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    assert "trajectory" in capsys.readouterr().out
    ref = load_map(out)[0]
    # a trajectory that does not overlap the scans in time
    late = Trajectory(gt.stamps + 1e4, gt.positions, gt.quaternions, gt.frame_id, gt.child_frame_id)
    write_tum(tmp_path / "late.tum", late)
    code = main(
        ["map", str(data.path("bags/room_loop")), "--poses", str(tmp_path / "late.tum"), "--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2 and "does not overlap" in err and err.count("\n") == 1
    np.testing.assert_array_equal(load_map(out)[0], ref)  # the earlier map is untouched
    code = main(["map", str(tmp_path / "missing.bag"), "--out", str(tmp_path / "x.yaml")])
    assert code == 2 and not (tmp_path / "x.yaml").exists()
