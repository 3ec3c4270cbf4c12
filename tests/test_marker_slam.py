"""Marker SLAM on synthetic sightings with known answers (fast) and its bad-input errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lego_slam.camera import CameraModel
from lego_slam.core import data
from lego_slam.core.errors import MarkerError
from lego_slam.core.geometry import invert_transform, make_transform
from lego_slam.core.trajectory import Trajectory
from lego_slam.marker_slam import (
    MARKER_MAP_FRAME,
    BundleConfig,
    MapperConfig,
    MarkerMap,
    baseline_map,
    build_marker_map,
    localize,
    map_error,
    marker_map_frame,
    root_to_marker_map,
    true_map,
    update_map,
)
from lego_slam.marker_slam.bundle import _Problem, _Start
from lego_slam.marker_slam.export import (
    read_markers_csv,
    read_markers_yaml,
    write_marker_map_bag,
    write_markers_csv,
    write_markers_yaml,
)
from lego_slam.marker_slam.motion import WHEELS, camera_motion, motion_priors
from lego_slam.marker_slam.smoother import _Smoother, smooth_localization
from lego_slam.marker_slam.synthetic import SyntheticConfig, look_at, synthetic_observations
from lego_slam.marker_slam.walls import fit_walls
from lego_slam.sim.world import load_world

CAM = CameraModel(
    np.array([[611.6, 0, 322.7], [0, 610.9, 237.4], [0, 0, 1]]),
    np.array([0.128, -0.262, 0.0011, -0.0007, 0]),
    640,
    480,
)


@pytest.fixture(scope="module")
def truth() -> MarkerMap:
    return true_map(load_world(data.path("worlds/room.yaml")))


def circle_cameras(n: int = 120, radius: float = 0.6) -> np.ndarray:
    """Optical frames on a circle around the room centre at marker height, looking outwards."""
    out = []
    for t in np.linspace(0, 2 * np.pi * 1.05, n):
        pos = np.array([2.5 + radius * np.cos(t), 2.0 + radius * np.sin(t), 0.25])
        out.append(look_at(pos, pos + np.array([np.cos(t + 0.3), np.sin(t + 0.3), 0.0])))
    return np.array(out)


@pytest.fixture(scope="module")
def circle(truth):
    P = circle_cameras()
    return P, synthetic_observations(
        truth, P, CAM, rng=np.random.default_rng(1), config=SyntheticConfig(noise_px=0.2)
    )


def test_update_map_is_listing3():
    T1 = np.eye(4)
    T1[:3, 3] = [0.3, 0.0, 2.0]
    T0 = np.eye(4)
    T0[:3, 3] = [0.0, 0.0, 2.0]
    m: dict = {}
    assert update_map(m, {7: T0, 8: T1}) == 7
    np.testing.assert_allclose(m[8][:3, 3], [0.3, 0.0, 0.0])
    T2 = np.eye(4)
    T2[:3, 3] = [0.6, 0.0, 2.0]
    assert update_map(m, {9: T2, 8: T1}) == 8  # 9 placed through 8, the first known one
    np.testing.assert_allclose(m[9][:3, 3], [0.6, 0.0, 0.0], atol=1e-12)
    assert update_map(m, {42: T0}) is None and 42 not in m


@pytest.mark.slow
def test_bundle_adjustment_beats_baseline(circle, truth):
    P, obs = circle
    base = map_error(baseline_map(obs).map, truth)
    res = build_marker_map(obs)
    opt = map_error(res.map, truth)
    assert len(opt.ids) >= 50
    assert opt.position_rmse < 0.01, opt.to_dict()
    assert base.position_rmse > 5 * opt.position_rmse, (base.to_dict(), opt.to_dict())
    assert res.bundle.rms_final < 0.35  # corner noise 0.2 px per axis → 0.28 px RMS
    # localisation against the optimised map recovers the cameras (after the map's alignment)
    loc = localize(obs, res.map)
    A = opt.T_true_est
    ok = loc.located & (loc.n_markers >= 2)
    err = np.linalg.norm((A @ loc.T_map_cam[ok])[:, :3, 3] - P[ok][:, :3, 3], axis=1)
    assert ok.sum() > 100 and np.sqrt(np.mean(err**2)) < 0.02


@pytest.mark.slow
def test_priors_keep_markers_level(circle, truth):
    _, obs = circle
    res = build_marker_map(obs, MapperConfig(bundle=BundleConfig(common_height=True, vertical=True)))
    up = np.array([0.0, 0.0, 1.0])  # the map's z: the root marker's y axis (the BA's `up`)
    h = res.map.centres @ up
    assert np.ptp(h) < 0.005
    assert np.abs(res.map.T[:, :3, 2] @ up).max() < 0.01  # normals horizontal
    # one marker fewer than the clean scene (35's sightings carried id 3): same level of accuracy
    assert map_error(res.map, truth).position_rmse < 0.015


def test_analytic_jacobian_matches_finite_differences(circle, truth):
    _, obs = circle
    sub = obs.subset(np.arange(0, 8))
    ids = sub.marker_ids
    T_m = invert_transform(truth.pose(int(ids[0]))) @ np.array([truth.pose(int(i)) for i in ids])
    P = circle_cameras()[:8]
    T_cam_map = invert_transform(invert_transform(truth.pose(int(ids[0]))) @ P)
    walls = ((tuple(truth.pose(int(ids[1]))[:3, 2]), 0.1, tuple(int(i) for i in ids[:3])),)
    rng = np.random.default_rng(5)
    moves = []  # relative poses off by ~10°, ~5 cm: residual rotations far from zero (J_l⁻¹ matters)
    for a, b in ((0, 3), (3, 7)):
        D = make_transform(Rotation.from_rotvec(rng.normal(0, 0.2, 3)).as_matrix(), rng.normal(0, 0.05, 3))
        moves.append((a, b, invert_transform(P[a]) @ P[b] @ D))
    W = motion_priors(np.array([P[0], P[3]]), np.arange(2), WHEELS, P[1])[0][3]  # a full 6 × 6 weight
    rel = ((*moves[0], (0.01, 0.01, 0.02, 0.005, 0.005, 0.01)), (*moves[1], W))
    for opts in (
        BundleConfig(),
        BundleConfig(
            common_height=True,
            vertical=True,
            planes=walls,
            distances=((0, 3, 0.2, 0.01), (3, 7, 0.3, 0.02)),
            relative_poses=rel,
        ),
    ):
        prob = _Problem(sub, _Start(np.arange(8), T_cam_map, ids, T_m, int(ids[0])), opts)
        x = prob.x0 + np.random.default_rng(3).normal(0, 0.01, len(prob.x0))
        J = prob.jacobian(x).toarray()
        num = np.empty_like(J)
        for k in range(len(x)):
            d = np.zeros(len(x))
            d[k] = 1e-6
            num[:, k] = (prob.residuals(x + d) - prob.residuals(x - d)) / 2e-6
        assert np.abs(J - num).max() < 1e-4 * max(1.0, np.abs(num).max())
        assert set(zip(*prob.sparsity().nonzero())) >= set(zip(*np.nonzero(np.abs(num) > 1e-9)))


@pytest.mark.slow
def test_duplicate_id_at_two_places_is_reported(truth):
    # marker 3 stuck a second time on the opposite wall, under id 3
    ids = truth.ids.copy()
    ids[truth.ids == 35] = 3
    fake = MarkerMap(ids, truth.T, truth.size, truth.dictionary)
    obs = synthetic_observations(fake, circle_cameras(), CAM, rng=np.random.default_rng(2))
    with pytest.raises(MarkerError, match="marker 3"):
        build_marker_map(obs)
    res = build_marker_map(obs, MapperConfig(on_inconsistent="drop"))
    assert 3 in res.dropped and 3 not in res.map
    # one marker fewer than the clean scene (35's sightings carried id 3): same level of accuracy
    assert map_error(res.map, truth).position_rmse < 0.015


def test_bad_input(truth):
    none = synthetic_observations(truth, circle_cameras()[:3] @ np.diag([1, 1, 1, 1.0]), CAM)
    none = none.without(none.marker_ids)
    with pytest.raises(MarkerError, match="no .*marker detected in any of 3 frames"):
        build_marker_map(none)
    one = synthetic_observations(truth, circle_cameras(), CAM)
    one = one.without([i for i in one.marker_ids if i != one.marker_ids[0]])
    with pytest.raises(MarkerError, match="only marker"):
        build_marker_map(one)
    with pytest.raises(MarkerError, match="only marker"):
        baseline_map(one)


@pytest.mark.slow
def test_files_round_trip(tmp_path, circle, truth):
    _, obs = circle
    mm = build_marker_map(obs).map
    write_markers_csv(tmp_path / "markers.csv", mm)
    back = read_markers_csv(tmp_path / "markers.csv", mm.size)
    np.testing.assert_array_equal(back.ids, mm.ids)
    np.testing.assert_allclose(back.T, mm.T, atol=2e-6)
    write_markers_yaml(tmp_path / "markers.yaml", mm)
    np.testing.assert_allclose(read_markers_yaml(tmp_path / "markers.yaml").T, mm.T, atol=2e-6)
    (tmp_path / "bad.csv").write_text("id,x\n")
    with pytest.raises(MarkerError, match="bad.csv"):
        read_markers_csv(tmp_path / "bad.csv", 0.1)
    from lego_slam.io import open_recording

    write_marker_map_bag(tmp_path / "bag", mm, 10.0, localize(obs, mm))
    rec = open_recording(tmp_path / "bag")
    i = int(mm.ids[5])
    np.testing.assert_allclose(rec.tf.lookup(MARKER_MAP_FRAME, f"marker_{i}", 10.0), mm.pose(i), atol=1e-6)
    import yaml

    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    durability = {  # metadata version 9: named policies (transient_local = latched)
        m["topic_metadata"]["name"]: m["topic_metadata"]["offered_qos_profiles"][0]["durability"]
        for m in meta["topics_with_message_count"]
    }
    assert durability["/markers"] == durability["/tf_static"] == "transient_local"
    assert durability["/camera_pose"] == "volatile"


@pytest.mark.slow
def test_same_id_twice_in_one_frame_is_reported(circle):
    _, obs = circle
    f = int(obs.frame[0])
    s = np.flatnonzero(obs.frame == f)[:2]
    ids = obs.ids.copy()
    ids[s[1]] = ids[s[0]]  # two different physical markers, both decoded as the same id
    twin = replace(obs, ids=ids)
    with pytest.raises(
        MarkerError, match=rf"marker {ids[s[0]]}: detected twice in the same frame, in 1 frame\(s\) \({f}\)"
    ):
        build_marker_map(twin)
    res = build_marker_map(twin, MapperConfig(on_inconsistent="drop"))
    assert int(ids[s[0]]) not in res.map and int(ids[s[0]]) in res.inconsistent


def test_motion_priors_are_the_camera_motion(circle):
    _, obs = circle  # frames stamped 0, 1, 2, ... s
    mount = make_transform(
        Rotation.from_euler("xyz", [-90, 0, -90], degrees=True).as_matrix(), [0.07, 0, 0.16]
    )
    obs = replace(obs, T_base_cam=mount)
    t = np.arange(2.0, 50.0)
    se2 = np.column_stack([0.1 * t, np.sin(0.1 * t), 0.05 * t])
    M = camera_motion(obs, Trajectory.from_se2(t, se2, frame_id="odom"))
    assert np.isnan(M[:2]).all() and np.isnan(M[50:]).all() and np.isfinite(M[2:50]).all()
    with pytest.raises(MarkerError, match="motion trajectory 'late' .* covers none of the 120 image stamps"):
        camera_motion(obs, Trajectory.from_se2(t + 500, se2, name="late"))
    base = Trajectory.from_se2(t, se2).matrices
    np.testing.assert_allclose(M[10], base[8] @ mount, atol=1e-12)
    pri = motion_priors(M, np.array([0, 10, 12, 20, 60]), WHEELS, mount)
    assert [p[:2] for p in pri] == [(10, 12), (12, 20)]  # frames without a pose are skipped
    np.testing.assert_allclose(pri[1][2], invert_transform(base[10] @ mount) @ base[18] @ mount, atol=1e-12)
    # σ in base_link axes (columns of W⁻¹): the base moved d metres and turned 0.05 rad per second
    for (fa, fb, _, W), k in zip(pri, (2, 8)):
        d = np.linalg.norm(se2[fb - 2, :2] - se2[fa - 2, :2])
        sig = WHEELS.sigmas(d, 0.05 * k)
        np.testing.assert_allclose(np.linalg.norm(np.linalg.inv(W), axis=0), sig, rtol=1e-9)
        assert sig[2] == WHEELS.rot + WHEELS.rot_per_m * d + WHEELS.rot_per_rad * 0.05 * k


def test_smoother_jacobian_and_known_answer(circle, truth):
    P, obs = circle
    obs = obs.subset(np.arange(0, 30))
    P = P[:30]
    loc = localize(obs, truth)
    prob = _Smoother(obs, truth, loc, np.array([0.05, 0.02, 0.1]), np.array([0.03, 0.05, 0.02]), 5.0)
    x = np.random.default_rng(0).normal(0, 0.05, 6 * prob.C)
    J = prob.linearize(x)[1].toarray()
    num = np.empty_like(J)
    for k in range(len(x)):
        d = np.zeros(len(x))
        d[k] = 1e-6
        num[:, k] = (prob.linearize(x + d, False)[0] - prob.linearize(x - d, False)[0]) / 2e-6
    assert np.abs(J - num).max() < 1e-4 * np.abs(num).max()

    # constant speed on the circle: better than frame by frame, and the same optimum from a start 5 cm off
    def rmse(loc_):
        return np.sqrt(np.mean(np.sum((loc_.T_map_cam[:, :3, 3] - P[:, :3, 3]) ** 2, axis=1)))

    sm = smooth_localization(obs, truth, loc)
    off = replace(loc, T_map_cam=loc.T_map_cam.copy())
    off.T_map_cam[:, :3, 3] += np.random.default_rng(4).normal(0, 0.03, (len(P), 3))
    sm_off = smooth_localization(obs, truth, off)
    assert rmse(sm) < 0.9 * rmse(loc) and rmse(off) > 0.04
    assert abs(rmse(sm_off) - rmse(sm)) < 1e-4 and np.nanmax(sm_off.rms) < 0.4


def test_fit_walls_takes_a_badly_turned_marker_by_its_position(truth):
    T = truth.T.copy()
    k = int(np.flatnonzero(truth.ids == 24)[0])  # on the x = 5 wall, turned 50° about the vertical
    T[k, :3, :3] = Rotation.from_euler("z", 50, degrees=True).as_matrix() @ T[k, :3, :3]
    walls = fit_walls(MarkerMap(truth.ids, T, truth.size), np.array([0.0, 0.0, 1.0]))
    wall = next(w for w in walls if 24 in w[2])
    assert np.allclose(wall[0], [-1, 0, 0], atol=1e-6) and abs(wall[1] + 5.0) < 1e-6
    assert set(wall[2]) == {int(m.id) for m in load_world(data.path("worlds/room.yaml")).markers
                            if abs(m.T_map_marker[0, 3] - 5.0) < 1e-6}  # fmt: skip


def test_start_poses_missing_where_the_first_marker_is_seen(circle, truth):
    """Odometry that starts a frame late (NaN camera pose) where only the first marker was seen."""
    P, obs = circle
    M = P.copy()
    M[0] = np.nan  # the first marker (the map's frame by default) is seen in frame 0 only at the start
    res = build_marker_map(obs, init=M, motion=M)
    assert res.map.root in set(obs.ids[np.isfinite(M[obs.frame, 0, 0])].tolist())  # a root with a known start
    assert map_error(res.map, truth).position_rmse < 0.02
    with pytest.raises(MarkerError, match="known initial camera pose"):
        build_marker_map(obs, init=np.full_like(P, np.nan))


# ------------------------------------------------------------------------ the map's frame: marker_map, z up
def test_root_to_marker_map_is_a_rotation_onto_z_up():
    T = root_to_marker_map()  # a wall marker: its y axis is the vertical
    np.testing.assert_allclose(T, [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], atol=1e-15)
    up = np.array([0.1, 0.95, -0.2])  # a tilted vertical (e.g. from a floor fit)
    T = root_to_marker_map(up)
    R = T[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0) and np.allclose(T[:3, 3], 0.0)
    np.testing.assert_allclose(R @ up / np.linalg.norm(up), [0, 0, 1], atol=1e-12)  # up → the map's z
    assert abs((R @ [1.0, 0, 0])[1]) < 1e-12 and (R @ [1.0, 0, 0])[0] > 0  # the marker's x: along the map's x
    np.testing.assert_allclose(root_to_marker_map([1.0, 0, 0])[:3, :3] @ [1.0, 0, 0], [0, 0, 1], atol=1e-12)
    with pytest.raises(MarkerError, match="vertical"):
        root_to_marker_map([0.0, 0.0, 0.0])


def _yaw_fit(a: np.ndarray, b: np.ndarray):
    """The rotation about z and the horizontal shift that best move points ``a`` (N, 3) onto ``b``."""
    ca, cb = a[:, :2].mean(0), b[:, :2].mean(0)
    u, v = a[:, :2] - ca, b[:, :2] - cb
    th = np.arctan2(np.sum(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]), np.sum(u * v))
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return lambda p: np.column_stack([(p[:, :2] - ca) @ R.T + cb, p[:, 2]])


def _assert_upright(mm, tol_deg):
    """Every (wall) marker of ``mm``: normal (z) horizontal, y axis along the map's +z."""
    R = mm.T[:, :3, :3]
    assert np.degrees(np.arcsin(np.abs(R[:, 2, 2]).max())) < tol_deg, mm.method  # normals horizontal
    assert np.degrees(np.arccos(R[:, 2, 1].min())) < tol_deg, mm.method  # y axes up


@pytest.mark.slow
def test_every_map_and_pose_is_in_the_z_up_marker_map(circle, truth):
    P, obs = circle
    res = build_marker_map(obs)
    room = build_marker_map(obs, MapperConfig(bundle=BundleConfig(common_height=True, vertical=True)))
    base = baseline_map(obs)
    loc = localize(obs, room.map)
    frames = {res.map.frame_id, res.initial.frame_id, base.map.frame_id, truth.frame_id,
              loc.camera_trajectory().frame_id, loc.base_trajectory().frame_id}  # fmt: skip
    assert frames == {MARKER_MAP_FRAME} == {"marker_map"}
    root = res.map.root
    assert root == obs.ids[0] and base.map.root == room.map.root == root
    # the root marker: at the origin, its x along the map's x, its y (the wall's vertical) along z
    for mm in (res.map, res.initial, base.map, room.map):
        np.testing.assert_allclose(mm.pose(root), root_to_marker_map(), atol=1e-12, err_msg=mm.method)
    # every wall marker upright: the maps bend by a few degrees (the report's by more), the room's
    # priors (markers upright w.r.t. the map's vertical) leave none
    for mm, tol in ((room.map, 0.1), (res.map, 5.0), (res.initial, 6.0), (base.map, 15.0)):
        _assert_upright(mm, tol)
    # the true layout in the frame built on the true root marker (a yaw and a translation of the world,
    # which is z up): the heights agree without any alignment; the rest after a yaw and a horizontal shift
    # only (the root's yaw is its weakest angle: face-on, it hardly changes its image, so the map turns)
    T_world_mm = marker_map_frame(truth.pose(root))
    np.testing.assert_allclose(T_world_mm[:3, 2], [0, 0, 1], atol=1e-9)
    t = truth.transformed(invert_transform(T_world_mm))
    est, true = room.map.centres, np.array([t.pose(i)[:3, 3] for i in room.map.ids])
    assert np.abs(est[:, 2] - true[:, 2]).max() < 0.005
    yaw = _yaw_fit(est, true)
    assert np.sqrt(np.mean(np.sum((yaw(est) - true) ** 2, axis=1))) < 0.01
    # the cameras of the bundle adjustment and of the localisation: in the same frame
    cams = ((room.bundle.T_map_cam, P[room.bundle.frames]), (loc.T_map_cam[loc.located], P[loc.located]))
    for T_cam, P_true in cams:
        cam_true = (invert_transform(T_world_mm) @ P_true)[:, :3, 3]
        assert np.median(np.abs(T_cam[:, 2, 3] - cam_true[:, 2])) < 0.01  # the camera height
        assert np.median(np.linalg.norm(yaw(T_cam[:, :3, 3]) - cam_true, axis=1)) < 0.02
        tilt = np.degrees(
            np.arccos(np.clip(-T_cam[:, 2, 1], -1, 1))
        )  # optical y: down (the cameras are level)
        assert np.median(tilt) < 0.5 and tilt.max() < 3.0
    np.testing.assert_allclose(room.bundle.T_map_m, room.map.T, atol=1e-12)
