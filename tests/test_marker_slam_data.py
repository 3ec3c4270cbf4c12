"""Marker SLAM on the bundled simulated recordings (ground truth in data/worlds/room.yaml)."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.core import data
from lego_slam.core.geometry import invert_transform
from lego_slam.core.trajectory import Trajectory, read_tum
from lego_slam.evaluation import ate
from lego_slam.io import open_recording
from lego_slam.marker_slam import (
    MARKER_MAP_FRAME,
    BundleConfig,
    MapperConfig,
    baseline_map,
    build_marker_map,
    localize,
    localize_planar,
    map_error,
    marker_map_frame,
    observe_recording,
    smooth_localization,
    true_map,
)
from lego_slam.marker_slam.export import read_markers_csv
from lego_slam.marker_slam.motion import WHEELS_GYRO, camera_motion
from lego_slam.sim.world import load_world
from lego_slam.slam.pipeline import wheel_gyro_odometry

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow

ROOM = BundleConfig(common_height=True, vertical=True)


@pytest.fixture(scope="module")
def spin():
    rec = open_recording(data.path("bags/room_spin"))
    obs = observe_recording(rec, 0.12, "DICT_4X4_100")
    truth = true_map(load_world(data.path("worlds/room.yaml")))
    return rec, obs, truth, baseline_map(obs)


@pytest.fixture(scope="module")
def spin_walls(spin):
    return build_marker_map(spin[1], MapperConfig(bundle=ROOM, walls=True))


def test_spin_unconstrained_map_beats_the_report(spin):
    rec, obs, truth, base = spin
    res = build_marker_map(obs)
    eb, eo = map_error(base.map, truth), map_error(res.map, truth)
    # of the 60 markers, the 380° turn sees 48; 27 is never larger than 24 px (4 px a cell: left out)
    assert len(eo.ids) == 47 and 27 in res.dropped
    assert eb.position_rmse > 0.3  # the report's spiral: tens of centimetres
    assert eo.position_rmse < 0.02, eo.to_dict()
    assert eb.position_rmse > 5 * eo.position_rmse
    assert res.bundle.rms_final < 0.4  # pixels


def test_spin_wall_constrained_map_within_1cm_1deg(spin, spin_walls):
    _, _, truth, base = spin
    eb, eo = map_error(base.map, truth), map_error(spin_walls.map, truth)
    assert spin_walls.map.info["walls"] == 4  # the outer walls (the partition holds 2 + 2: too few)
    assert eo.position_rmse < 0.01 and eo.rotation_rmse < 1.0, eo.to_dict()
    assert eb.position_rmse > 5 * eo.position_rmse and eb.rotation_rmse > 5 * eo.rotation_rmse


def test_spin_map_is_z_up_on_its_first_marker(spin, spin_walls):
    """The map's frame (marker_map): z up, so it meets the world's vertical without any alignment."""
    rec, obs, truth, base = spin
    mm = spin_walls.map
    assert mm.frame_id == spin_walls.initial.frame_id == base.map.frame_id == MARKER_MAP_FRAME == "marker_map"
    R = mm.T[:, :3, :3]
    assert np.degrees(np.arcsin(np.abs(R[:, 2, 2]).max())) < 0.5  # every normal horizontal
    assert np.degrees(np.arccos(R[:, 2, 1].min())) < 0.5  # every marker's y axis up
    # heights above the first marker's centre, as in the world: no alignment at all
    T_world_mm = marker_map_frame(truth.pose(mm.root))
    h_true = np.array([(invert_transform(T_world_mm) @ truth.pose(i))[2, 3] for i in mm.ids])
    assert np.abs(mm.centres[:, 2] - h_true).max() < 0.01
    loc = localize(obs, mm)
    assert loc.camera_trajectory().frame_id == loc.base_trajectory().frame_id == MARKER_MAP_FRAME
    # the robot's base_link stays at the floor's height: the true one, in the map's frame
    base_z = (loc.T_map_cam[loc.located] @ invert_transform(obs.T_base_cam))[:, 2, 3]
    gt_z = (invert_transform(T_world_mm) @ rec.ground_truth.interpolate(obs.stamps).matrices)[:, 2, 3]
    assert abs(np.median(base_z) - np.median(gt_z)) < 0.02


def _camera_errors(rec, obs, mm, truth):
    loc = localize(obs, mm)
    A = map_error(mm, truth).T_true_est
    gt = rec.ground_truth.interpolate(obs.stamps).matrices @ obs.T_base_cam
    ok = loc.located
    d = np.linalg.norm((A @ loc.T_map_cam[ok])[:, :3, 3] - gt[ok][:, :3, 3], axis=1)
    return loc, d


def test_spin_camera_localisation(spin, spin_walls):
    rec, obs, truth, _ = spin
    loc, d = _camera_errors(rec, obs, spin_walls.map, truth)
    assert loc.located.all()
    assert np.median(d) < 0.025, np.median(d)
    assert np.sqrt(np.mean(d**2)) < 0.06


def test_spin_free_6dof_smoothed_camera_ate_2cm(spin, spin_walls):
    rec, obs, _, _ = spin
    gt = rec.ground_truth
    gtc = Trajectory.from_matrices(gt.stamps, gt.matrices @ obs.T_base_cam, frame_id="map")
    per_frame = localize(obs, spin_walls.map)
    smooth = smooth_localization(obs, spin_walls.map, per_frame)
    a_frame, a_smooth = ate(per_frame.camera_trajectory(), gtc), ate(smooth.camera_trajectory(), gtc)
    assert smooth.located.all()
    assert a_smooth.rmse <= 0.02 and ate(smooth.base_trajectory(), gt).rmse <= 0.02, a_smooth.rmse
    assert a_frame.rmse > 2 * a_smooth.rmse  # frame by frame: pitch and height trade (4 cm)
    assert np.nanmedian(smooth.rms) < 0.5  # the corners still fit (pixels)


def test_spin_planar_camera_ate_2cm(spin, spin_walls):
    rec, obs, truth, _ = spin
    loc = localize_planar(obs, spin_walls.map, localize(obs, spin_walls.map))
    gt = rec.ground_truth
    gtc = Trajectory.from_matrices(gt.stamps, gt.matrices @ obs.T_base_cam, frame_id="map")
    a_cam = ate(loc.camera_trajectory(), gtc)
    a_base = ate(loc.base_trajectory(), gt)
    assert loc.located.all()
    assert a_cam.rmse <= 0.02 and a_base.rmse <= 0.02, (a_cam.rmse, a_base.rmse)
    # the 6-DOF solution of the same frames is worse: pitch/height seen only through 12 cm markers
    _, d = _camera_errors(rec, obs, spin_walls.map, truth)
    assert np.sqrt(np.mean(d**2)) > 1.5 * a_cam.rmse


@pytest.fixture(scope="module")
def loop():
    rec = open_recording(data.path("bags/room_loop"))
    obs = observe_recording(rec, 0.12, "DICT_4X4_100", step=2)
    return rec, obs, true_map(load_world(data.path("worlds/room.yaml")))


def test_loop_map_within_3cm_with_the_robots_motion(loop):
    # camera alone: 14 cm (markers 0-7 never share a frame with the rest; docs/benchmarks/marker_slam.md)
    rec, obs, truth = loop
    M = camera_motion(obs, wheel_gyro_odometry(rec))
    config = MapperConfig(bundle=ROOM, walls=True, motion_noise=WHEELS_GYRO, on_inconsistent="drop")
    res = build_marker_map(obs, config, init=M, motion=M)
    e = map_error(res.map, truth)
    assert len(e.ids) == 52 and e.position_rmse <= 0.03 and e.rotation_rmse < 1.0, e.to_dict()
    assert res.bundle.rms_final < 0.4  # the prior does not bend the corners
    # the robot from the camera alone against that map: planar with gated tracking (ICP: 4 cm)
    loc = localize(obs, res.map)
    planar = localize_planar(obs, res.map, loc)
    assert ate(planar.base_trajectory(), rec.ground_truth).rmse < 0.025
    free = smooth_localization(obs, res.map, loc)  # 6 DOF, constant-velocity smoother
    assert ate(free.base_trajectory(), rec.ground_truth).rmse < 0.025


def test_cli_markers(tmp_path):
    out = tmp_path / "m"
    assert (
        main(["markers", str(data.path("bags/room_spin")), "--out", str(out), "--constrain", "--planar"]) == 0
    )
    lines = (out / "markers.csv").read_text().splitlines()
    assert lines[0] == "id,x,y,z,qx,qy,qz,qw" and len(lines) == 48  # 47 markers (27 is too small)
    assert (out / "base.tum").exists() and (out / "bag" / "metadata.yaml").exists()
    gt = open_recording(data.path("bags/room_spin")).ground_truth
    assert ate(read_tum(out / "base.tum"), gt).rmse <= 0.02


def test_cli_markers_loop_with_motion(tmp_path, loop):
    out = tmp_path / "loop"
    bag = str(data.path("bags/room_loop"))
    args = ["markers", bag, "--out", str(out), "--step", "4", "--constrain", "--motion", "gyro", "--no-bag"]
    assert main(args + ["--drop-inconsistent"]) == 0
    e = map_error(read_markers_csv(out / "markers.csv", 0.12), loop[2])
    assert len(e.ids) == 52 and e.position_rmse <= 0.03, e.to_dict()  # camera only: 14 cm


def test_cli_markers_loop_with_slam_motion_beats_the_gyro(tmp_path, loop):
    bag = str(data.path("bags/room_loop"))
    errors = {}
    for motion in ("gyro", "slam"):
        out = tmp_path / motion
        args = [
            "markers",
            bag,
            "--out",
            str(out),
            "--step",
            "4",
            "--constrain",
            "--motion",
            motion,
            "--no-bag",
        ]
        assert main(args + ["--drop-inconsistent", "-q"]) == 0
        errors[motion] = map_error(read_markers_csv(out / "markers.csv", 0.12), loop[2])
    assert len(errors["slam"].ids) == len(errors["gyro"].ids) == 52
    # the loop-closed lidar trajectory and the wheels + gyro both hold the map within a centimetre:
    # the markers' size calibrates the motion's scale (BundleConfig.motion_scale_sigma), so the
    # wheels' scale error no longer stretches the map
    assert max(e.position_rmse for e in errors.values()) < 0.01, {k: v.to_dict() for k, v in errors.items()}


def test_cli_wrong_dictionary_exits_2(tmp_path, capsys):
    bag = str(data.path("bags/room_spin"))
    code = main(
        ["markers", bag, "--out", str(tmp_path / "x"), "--dictionary", "DICT_6X6_50", "--size", "0.12"]
        + ["--step", "24", "-q"]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "no DICT_6X6_50 marker detected in any of 12 frames" in err and err.count("\n") == 1
    assert main(["markers", bag, "--out", str(tmp_path / "y"), "--dictionary", "DICT_NOPE"]) == 2
    assert "unknown ArUco dictionary" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    for bad in (
        ["--step", "0"],
        ["--keyframe-step", "0"],
        ["--size", "-0.1"],
        ["--baseline", "--motion", "gyro"],
    ):
        assert main(["markers", bag, "--out", str(tmp_path / "z"), *bad]) == 2
        assert bad[0] in capsys.readouterr().err
    assert not (tmp_path / "z").exists()
    (tmp_path / "file").write_text("keep me")
    assert main(["markers", bag, "--out", str(tmp_path / "file")]) == 2
    assert "is a file" in capsys.readouterr().err and (tmp_path / "file").read_text() == "keep me"
