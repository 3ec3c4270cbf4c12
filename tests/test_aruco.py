"""lego_slam.aruco: detection on a real photo, pose accuracy on rendered markers, ambiguity, frames."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from lego_slam.aruco import (
    MarkerDetector,
    PoseConfig,
    camera_in_marker,
    camera_mount,
    estimate_pose,
    estimate_poses,
    get_dictionary,
    marker_object_points,
    poses_in_frame,
)
from lego_slam.camera import CameraModel
from lego_slam.core.errors import MarkerError
from lego_slam.core.geometry import invert_transform, make_transform, rotation_angle

# OpenCV's own test (test_aruco_tutorial.cpp), see ../shared/data/README.md; TL, TR, BR, BL.
GOLD = {
    40: [(359, 310), (404, 310), (410, 350), (362, 350)],
    98: [(427, 255), (469, 256), (477, 289), (434, 288)],
    62: [(233, 273), (190, 273), (196, 241), (237, 241)],
    23: [(298, 185), (334, 186), (335, 212), (297, 211)],
    124: [(425, 163), (430, 186), (394, 186), (390, 162)],
    203: [(195, 155), (230, 155), (227, 178), (190, 178)],
}

CAM = CameraModel(np.array([[615.0, 0, 320], [0, 615, 240], [0, 0, 1]]), np.zeros(5), 640, 480)
FACING = np.diag([1.0, -1.0, -1.0])  # marker z towards the camera, x right, y up in the image


def render_marker(cam, T_cam_m, marker_id, size, dictionary="DICT_4X4_100", rng=None, ss=4):
    """A grey image with one marker (one white cell of quiet zone) at ``T_cam_m``; supersampled ×ss.

    Blur and noise (with ``rng``) act on linear light, then the image is gamma-encoded (2.2).
    """
    d = get_dictionary(dictionary)
    cells = d.markerSize + 2
    px = 60 * cells
    q = px // cells
    tex = np.full((px + 2 * q, px + 2 * q), 255, np.uint8)
    tex[q : q + px, q : q + px] = cv2.aruco.generateImageMarker(d, marker_id, px)
    tex = (12 + tex * (240 / 255)).astype(np.uint8)  # black ink reflects a few per cent of the light
    src = np.array([[q, q], [q + px, q], [q + px, q + px], [q, q + px]], np.float32) - 0.5
    pts = marker_object_points(size) @ T_cam_m[:3, :3].T + T_cam_m[:3, 3]
    Ks = cam.K.copy()
    Ks[:2] *= ss
    Ks[:2, 2] += (ss - 1) / 2  # pixel centres of the fine grid
    uv = pts @ Ks.T
    H = cv2.getPerspectiveTransform(src, (uv[:, :2] / uv[:, 2:]).astype(np.float32))
    big = cv2.warpPerspective(tex, H, (cam.width * ss, cam.height * ss), borderValue=60)
    img = cv2.resize(big, cam.size, interpolation=cv2.INTER_AREA).astype(np.float64)
    if rng is not None:
        img = cv2.GaussianBlur(img, (0, 0), 0.8) + rng.normal(0.0, 2.0, img.shape)
    img = 255.0 * (np.clip(img, 0, 255) / 255.0) ** (1 / 2.2)  # gamma-encoded like a camera's output
    return np.clip(img, 0, 255).astype(np.uint8)


def test_real_photo_gold_corners(shared_data):
    img = cv2.imread(str(shared_data("opencv/aruco/singlemarkersoriginal.jpg")))
    # OpenCV's own refinement reproduces OpenCV's gold corners within its 1 px tolerance
    found = MarkerDetector("DICT_6X6_250", refinement="subpix").detect(img)
    assert sorted(found.ids.tolist()) == sorted(GOLD)
    for mid, gold in GOLD.items():
        assert np.abs(found.corners_of(mid) - np.array(gold)).max() <= 1.0, mid
    # the gold corners are OpenCV's unrefined polygon, which lies half a pixel inside the
    # printed edge; the kit's default (edge lines) finds the edge itself, further out
    lines = MarkerDetector("DICT_6X6_250").detect(img)
    assert sorted(lines.ids.tolist()) == sorted(GOLD)
    radial = []
    for mid, gold in GOLD.items():
        g = np.array(gold, float)
        out = (g - g.mean(0)) / np.linalg.norm(g - g.mean(0), axis=1, keepdims=True)
        radial.append(((lines.corners_of(mid) - g) * out).sum(axis=1))
    assert 0.3 < np.mean(radial) < 1.0 and np.abs(radial).max() < 1.5


def test_real_photo_poses(shared_data):
    img = cv2.imread(str(shared_data("opencv/aruco/singlemarkersoriginal.jpg")), cv2.IMREAD_GRAYSCALE)
    cam = CameraModel.load(shared_data("opencv/aruco/tutorial_camera_params.yml"), size=(640, 480))
    found = MarkerDetector("DICT_6X6_250").detect(img)
    poses = estimate_poses(found, 0.05, cam)
    assert [p.id for p in poses] == found.ids.tolist()
    for p in poses:
        assert p.error < 0.5 and p.T_cam_m[2, 3] > 0
        # the marker's z axis points back at the camera
        assert p.T_cam_m[:3, 2] @ p.T_cam_m[:3, 3] < 0
        # re-projecting the model corners with the pose gives the detected corners
        uv = cam.project(marker_object_points(0.05) @ p.T_cam_m[:3, :3].T + p.T_cam_m[:3, 3])
        assert np.abs(uv - found.corners_of(p.id)).max() < 0.6
    # all the bit edges: corners within 0.4 px of the edge lines' and more consistent with a rigid
    # square seen through the calibrated lens (four corners leave two degrees of freedom to check)
    edges = MarkerDetector("DICT_6X6_250", refinement="edges", camera=cam).detect(img)
    assert edges.ids.tolist() == found.ids.tolist()
    assert np.abs(edges.corners - found.corners).max() < 0.4
    rms = {
        k: [q.error for q in estimate_poses(d, 0.05, cam)] for k, d in (("lines", found), ("edges", edges))
    }
    assert max(rms["edges"]) < 0.25 and np.median(rms["edges"]) < 0.5 * np.median(rms["lines"]), rms


@pytest.mark.parametrize("distance", [1.0, 1.5, 2.0])
def test_pose_accuracy_against_truth(distance):
    """12 cm DICT_4X4 markers (the room's) at 1-2 m: position <= 1 cm, orientation <= 2 degrees.

    Face-on at 2 m the tilt is not observable to 2 degrees (a 5 degree tilt moves
    the corners of a 37 px marker by ~0.1 px): there the pose must say so through
    its covariance (orientation sigma above 2 degrees).
    """
    rng = np.random.default_rng(7)
    det = MarkerDetector("DICT_4X4_100")
    missed = 0
    for angle in (0.0, 10.0, 25.0, 40.0, 60.0):
        for axis in ((0, 1, 0), (1, 0, 0)):
            R = FACING @ cv2.Rodrigues(np.radians(angle) * np.array(axis, float))[0]
            T = make_transform(R, [0.05, -0.03, distance])
            found = det.detect(render_marker(CAM, T, 11, 0.12, rng=rng))
            if found.ids.tolist() != [11]:
                missed += 1  # a 35 px marker's bits do not always decode
                continue
            # a prior 10 degrees off resolves the face-on ambiguity
            prior = T @ make_transform(cv2.Rodrigues(np.radians([6.0, -8.0, 0.0]))[0])
            p = estimate_pose(found.corners[0], 0.12, CAM, marker_id=11, prior=prior)
            pos_err = np.linalg.norm(p.tvec - T[:3, 3])
            ang_err = np.degrees(rotation_angle(T[:3, :3].T @ p.T_cam_m[:3, :3]))
            assert pos_err <= 0.01, (angle, axis, pos_err)
            assert pos_err <= 3 * p.position_sigma + 0.002
            if distance < 2.0 or angle >= 10.0:
                assert ang_err <= 2.0, (angle, axis, ang_err)
            else:
                assert p.rotation_sigma > 2.0, (ang_err, p.rotation_sigma)  # the pose says it is unsure
    assert missed <= 1


def test_lines_refinement_beats_opencv_subpix():
    """OpenCV's corner window pulls the outer corners inwards: the marker looks farther away."""
    rng = np.random.default_rng(3)
    T = make_transform(FACING @ cv2.Rodrigues(np.radians([0.0, 30.0, 0.0]))[0], [0.0, 0.0, 2.0])
    img = render_marker(CAM, T, 5, 0.12, rng=rng)
    truth = CAM.project(marker_object_points(0.12) @ T[:3, :3].T + T[:3, 3])
    err = {}
    for method in ("lines", "subpix"):
        c = MarkerDetector("DICT_4X4_100", refinement=method).detect(img).corners_of(5)
        err[method] = np.abs(c - truth).max()
    assert err["lines"] < 0.15 and err["lines"] < 0.5 * err["subpix"], err


def test_frontal_far_marker_is_ambiguous_and_prior_disambiguates():
    T = make_transform(FACING @ cv2.Rodrigues(np.radians([0.0, 4.0, 0.0]))[0], [0.0, 0.0, 2.5])
    corners = CAM.project(marker_object_points(0.12) @ T[:3, :3].T + T[:3, 3])
    noisy = corners + np.random.default_rng(0).normal(0, 0.3, corners.shape)
    p = estimate_pose(noisy, 0.12, CAM)
    assert p.ambiguous and 0.6 < p.ratio <= 1.0
    # both IPPE solutions mirror each other about the line of sight: tilts of opposite sign
    tilt = [np.degrees(np.arctan2(M[0, 2], -M[2, 2])) for M in (p.T_cam_m, p.T_alt)]
    assert tilt[0] * tilt[1] < 0
    right = estimate_pose(noisy, 0.12, CAM, prior=T)
    assert rotation_angle(T[:3, :3].T @ right.T_cam_m[:3, :3]) < rotation_angle(
        T[:3, :3].T @ right.T_alt[:3, :3]
    )
    # steep and close: one clear solution
    T2 = make_transform(FACING @ cv2.Rodrigues(np.radians([0.0, 45.0, 0.0]))[0], [0.1, 0.0, 0.8])
    c2 = CAM.project(marker_object_points(0.12) @ T2[:3, :3].T + T2[:3, 3])
    p2 = estimate_pose(c2, 0.12, CAM)
    assert not p2.ambiguous and p2.ratio < 0.05
    np.testing.assert_allclose(p2.T_cam_m, T2, atol=1e-6)


def test_marker_frame_convention():
    """Upright marker facing the camera: x to the image right, y to the image top, z at the camera."""
    T = make_transform(FACING, [0.0, 0.0, 1.0])
    found = MarkerDetector("DICT_4X4_100").detect(render_marker(CAM, T, 3, 0.12))
    tl, tr, br, bl = found.corners_of(3)
    assert tl[0] < tr[0] and tl[1] < bl[1] and br[0] > bl[0]  # TL, TR, BR, BL order in the image
    p = estimate_pose(found.corners[0], 0.12, CAM, prior=T)
    np.testing.assert_allclose(p.T_cam_m[:3, :3], FACING, atol=0.02)
    np.testing.assert_allclose(camera_in_marker(p)[:3, 3], [0, 0, 1.0], atol=0.005)


def test_poses_in_base_frame():
    T_base_optical = make_transform(np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]]), [0.08, 0.0, 0.20])
    T_cam_m = make_transform(FACING, [0.1, 0.0, 1.5])
    corners = CAM.project(marker_object_points(0.12) @ T_cam_m[:3, :3].T + T_cam_m[:3, 3])
    p = estimate_pose(corners, 0.12, CAM, marker_id=4, prior=T_cam_m)
    worse = estimate_pose(corners + [[0.8, 0], [-0.8, 0.5], [0, 0], [0.3, -0.6]], 0.12, CAM, marker_id=4)
    out = poses_in_frame([worse, p], T_base_optical)
    assert list(out) == [4]
    T_base_m = out[4]
    # 1.5 m ahead of the camera, 0.1 m to its right; marker x points to the robot's right
    np.testing.assert_allclose(T_base_m[:3, 3], [0.08 + 1.5, -0.1, 0.20], atol=1e-6)
    np.testing.assert_allclose(T_base_m[:3, 0], [0, -1, 0], atol=1e-6)
    np.testing.assert_allclose(invert_transform(T_base_optical) @ T_base_m, T_cam_m, atol=1e-6)


def test_sizes_per_id_and_empty_frames():
    det = MarkerDetector("DICT_4X4_100")
    empty = det.detect(np.full((480, 640), 128, np.uint8))
    assert len(empty) == 0 and empty.corners.shape == (0, 4, 2)
    assert estimate_poses(empty, 0.1, CAM) == []
    T = make_transform(FACING, [0.0, 0.0, 1.0])
    found = det.detect(render_marker(CAM, T, 9, 0.12))
    assert estimate_poses(found, {8: 0.1}, CAM) == []  # unknown size: no pose
    (p,) = estimate_poses(found, {9: 0.12}, CAM, priors={9: T})
    assert p.id == 9 and p.size == 0.12 and abs(p.distance - 1.0) < 0.005
    with pytest.raises(KeyError, match="seen: \\[9\\]"):
        found.corners_of(1)


def test_bad_configuration():
    with pytest.raises(MarkerError, match="unknown ArUco dictionary 'DICT_9X9_1'.*DICT_6X6_250"):
        MarkerDetector("DICT_9X9_1")
    with pytest.raises(MarkerError, match="no parameter 'adaptiveThresh'"):
        MarkerDetector(adaptiveThresh=3)
    with pytest.raises(MarkerError, match="corner refinement 'best'"):
        MarkerDetector(refinement="best")
    assert get_dictionary("6x6_250").markerSize == 6


def test_simulated_frames_pose_error_by_distance_and_angle():
    """The simulator's D435 (distortion, blur, noise, gamma) looking at a 12 cm marker of the room."""
    from lego_slam.aruco.accuracy import SweepConfig, accuracy_sweep
    from lego_slam.core import data
    from lego_slam.sim.camera import CameraParams
    from lego_slam.sim.world import load_world

    world = load_world(data.path("worlds/room.yaml"))
    sweep = SweepConfig(distances=[1.0, 1.5, 2.0], angles=[0.0, 20.0, 40.0, 60.0])
    r = accuracy_sweep(world, CameraParams(), 12, sweep, np.random.default_rng(5))
    assert r["detected"].all()
    assert r["position_error"].max() <= 0.01, r["position_error"]
    oblique = r["angle"] >= 20.0
    assert r["angle_error"][oblique].max() <= 2.0, r["angle_error"]
    # face-on the tilt is weakly observed: the covariance must cover the error it makes
    face_on = ~oblique
    assert np.all(r["angle_error"][face_on] <= 3 * r["rotation_sigma"][face_on])
    # farther is worse: the errors grow with distance
    assert r["position_error"][r["distance"] == 2.0].mean() > r["position_error"][r["distance"] == 1.0].mean()


def test_room_spin_markers_in_base_link():
    """Bundled bag: the static camera mount from /tf_static, marker poses in base_link vs ground truth."""
    from lego_slam.aruco import camera_mount
    from lego_slam.core import data
    from lego_slam.core.geometry import rpy_to_matrix
    from lego_slam.io import open_recording
    from lego_slam.sim.world import load_world

    rec = open_recording(data.path("bags/room_spin"))
    T_base_opt = camera_mount(rec)
    R_link_opt = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    np.testing.assert_allclose(T_base_opt[:3, 3], [0.07, 0.0, 0.16], atol=1e-6)  # truth.yaml camera_mount_xyz
    np.testing.assert_allclose(T_base_opt[:3, :3], rpy_to_matrix(0.0, -0.035, 0.0) @ R_link_opt, atol=1e-6)
    markers = {m.id: m for m in load_world(data.path("worlds/room.yaml")).markers}
    cam = CameraModel.from_camera_info(rec.camera())
    det = MarkerDetector("DICT_4X4_100")
    near, seen = [], set()
    for stamp, frame in rec.image().frames(range(0, 288, 12)):
        T_map_base = rec.ground_truth.interpolate(np.array([stamp])).matrices[0]
        for mid, T_base_m in poses_in_frame(estimate_poses(det.detect(frame), 0.12, cam), T_base_opt).items():
            assert mid in markers  # no false ids
            seen.add(mid)
            truth = invert_transform(T_map_base) @ markers[mid].T_map_marker
            if np.linalg.norm(truth[:3, 3]) <= 2.0:  # the 1-2 m range
                near.append(np.linalg.norm(T_base_m[:3, 3] - truth[:3, 3]))
    assert len(seen) >= 30 and len(near) >= 10  # a 380 degree turn sees most of the room's 60 markers
    assert np.median(near) < 0.01 and np.max(near) < 0.03, np.round(near, 4)


def test_drawing_outlines_and_axes():
    from lego_slam.viz.camera import draw_axes, draw_markers

    T = make_transform(FACING @ cv2.Rodrigues(np.radians([0.0, 20.0, 0.0]))[0], [0.0, 0.0, 1.0])
    img = render_marker(CAM, T, 3, 0.12)
    found = MarkerDetector("DICT_4X4_100").detect(img)
    poses = estimate_poses(found, 0.12, CAM, priors={3: T})
    out = draw_markers(img, found, poses, CAM)
    assert out.shape == (480, 640, 3) and img.ndim == 2  # input untouched, colour output
    # the outline is drawn in green on the detected edge; the x axis ends in red at its projection
    tl, tr = found.corners_of(3)[:2]
    mid = ((tl + tr) / 2).round().astype(int)
    assert out[mid[1], mid[0], 1] > 200 and out[mid[1], mid[0], 2] < 100
    x_end = CAM.project((T[:3, :3] @ [0.05, 0.0, 0.0] + T[:3, 3])[None])[0].round().astype(int)
    patch = draw_axes(img, CAM, T, 0.06)[x_end[1] - 2 : x_end[1] + 3, x_end[0] - 2 : x_end[0] + 3]
    assert (patch[..., 2] > 200).any() and (patch[..., 0] < 60).any()


def test_edge_model_samples_lie_on_black_white_boundaries():
    from lego_slam.aruco.edges import edge_model, marker_grid

    for mid in (0, 12, 37):
        m = edge_model("DICT_4X4_100", mid, 4)
        grid = marker_grid(
            "DICT_4X4_100", mid
        )  # margin included: cell (i, j) of the marker is grid[i + 1, j + 1]
        assert m.cells == 6 and len(m.points) > 4 * 4 * 4  # more than the four outer sides
        cell = m.points * m.cells + 1.0  # padded-grid units
        for step, want in ((-0.3, 0.0), (0.3, 1.0)):  # the dark side behind the normal, the light side ahead
            x, y = (cell + step * m.normals).T
            assert np.all(grid[y.astype(int), x.astype(int)] == want), mid
        # on a cell boundary across the edge; a quarter cell or more from the black square's corners
        across = np.where(m.normals[:, 0] != 0, cell[:, 0], cell[:, 1])
        assert np.allclose(across % 1, 0)
        corners = np.array([[1.0, 1.0], [7.0, 1.0], [7.0, 7.0], [1.0, 7.0]])
        assert np.linalg.norm(cell[:, None] - corners, axis=2).min() >= 0.25 - 1e-9


def test_edges_refinement_on_oblique_marker():
    """All bit edges of the decoded marker: corners and orientation of an oblique far marker improve."""
    rng = np.random.default_rng(3)
    lines = MarkerDetector("DICT_4X4_100")
    edges = MarkerDetector("DICT_4X4_100", refinement="edges", camera=CAM)
    offsets = MarkerDetector("DICT_4X4_100", refinement="edges", camera=CAM, edge_offsets=True)
    err = {"lines": [], "edges": [], "offsets": []}
    for angle in (15.0, 30.0):
        T = make_transform(FACING @ cv2.Rodrigues(np.radians([0.0, angle, 0.0]))[0], [0.05, -0.03, 2.0])
        truth = CAM.project(marker_object_points(0.12) @ T[:3, :3].T + T[:3, 3])
        for _ in range(3):
            img = render_marker(CAM, T, 11, 0.12, rng=rng)
            for name, det in (("lines", lines), ("edges", edges), ("offsets", offsets)):
                c = det.detect(img).corners_of(11)
                p = estimate_pose(c, 0.12, CAM, prior=T)
                ang = np.degrees(rotation_angle(T[:3, :3].T @ p.T_cam_m[:3, :3]))
                err[name].append((np.sqrt(np.mean(np.sum((c - truth) ** 2, axis=1))), ang))
    e, li, o = np.array(err["edges"]), np.array(err["lines"]), np.array(err["offsets"])
    assert e[:, 0].mean() < 0.75 * li[:, 0].mean(), (e[:, 0], li[:, 0])
    assert e[:, 1].max() < 0.6 and e[:, 1].mean() < li[:, 1].mean(), (e[:, 1], li[:, 1])
    # only the inner edges' directions (their offsets free): the corners improve as much
    assert o[:, 0].mean() < 0.75 * li[:, 0].mean() and o[:, 1].mean() < li[:, 1].mean(), (o, li)


def test_tilt_floor_and_covariance_face_on():
    """Face-on at 2 m: the first-order tilt sigma is 2 sigma Z^2 / (f s^2); the covariance covers the error."""
    from lego_slam.aruco.accuracy import tilt_floor
    from lego_slam.aruco.pose import _covariance

    f, s, Z, sigma = 615.0, 0.12, 2.0, 0.05
    T = make_transform(FACING, [0.0, 0.0, Z])
    corners = CAM.project(marker_object_points(s) @ T[:3, :3].T + T[:3, 3])
    C = _covariance(marker_object_points(s), T, CAM, sigma)
    # both tilt axes (optical x and y, in the marker's plane) have the floor's sigma
    np.testing.assert_allclose(np.degrees(np.sqrt(np.diag(C)[:2])), tilt_floor(sigma, s, f, Z), rtol=0.03)
    rng = np.random.default_rng(0)
    errors, sigmas = [], []
    for _ in range(200):
        noisy = corners + rng.normal(0.0, sigma, corners.shape)
        p = estimate_pose(noisy, s, CAM, config=PoseConfig(corner_sigma=sigma))
        errors.append(np.degrees(rotation_angle(T[:3, :3].T @ p.T_cam_m[:3, :3])))
        sigmas.append(p.rotation_sigma)
    errors, sigmas = np.array(errors), np.array(sigmas)
    # the estimator does worse than the first-order floor (the width/height ratio cue) ...
    assert np.sqrt(np.mean(errors**2)) > np.sqrt(2) * tilt_floor(sigma, s, f, Z)
    # ... and the covariance, with the spread of the two IPPE solutions, says so: a 2-D Gaussian
    # error is within 2 sigma 86 % of the time
    assert np.mean(errors <= 2 * sigmas) > 0.7


@pytest.mark.slow
def test_simulated_area_sampled_frames_with_edges_refinement():
    """Pixels that integrate light over their area (supersample 3): what the edges refinement reaches.

    The default frames sample the marker texture at pixel centres, which leaves an
    edge lying along the pixel grid up to a quarter pixel off (docs/benchmarks/aruco.md).
    """
    import dataclasses

    from lego_slam.aruco.accuracy import SweepConfig, accuracy_sweep
    from lego_slam.core import data
    from lego_slam.sim.camera import CameraParams
    from lego_slam.sim.world import load_world

    world = load_world(data.path("worlds/room.yaml"))
    params = dataclasses.replace(CameraParams(), supersample=3)
    cam = CameraModel.from_camera_info(params.to_camera_info())
    sweep = SweepConfig(distances=[1.0, 1.5, 2.0], angles=[0.0, 20.0, 40.0], repeats=2)
    r = {
        m: accuracy_sweep(
            world,
            params,
            12,
            sweep,
            np.random.default_rng(5),
            detector=MarkerDetector("DICT_4X4_100", refinement=m, camera=cam),
        )
        for m in ("lines", "edges")
    }
    e = r["edges"]
    assert e["detected"].all() and e["position_error"].max() <= 0.005, e["position_error"]
    oblique = e["angle"] >= 20.0
    assert e["angle_error"][oblique].max() <= 0.6, e["angle_error"]
    assert e["angle_error"][~oblique & (e["distance"] <= 1.5)].max() <= 2.5, e["angle_error"]
    # the inner edges halve the corner noise and the oblique orientation error
    assert e["corner_error"].mean() < r["lines"]["corner_error"].mean()
    assert e["angle_error"][oblique].mean() < 0.8 * r["lines"]["angle_error"][oblique].mean()


def test_edges_refinement_without_camera_and_edge_cases():
    from lego_slam.aruco import EdgeFitConfig, refine_corners_edges

    T = make_transform(FACING @ cv2.Rodrigues(np.radians([10.0, 25.0, 0.0]))[0], [0.05, -0.03, 1.2])
    img = render_marker(CAM, T, 11, 0.12, rng=np.random.default_rng(1))
    start = MarkerDetector("DICT_4X4_100").detect(img)
    fit = EdgeFitConfig(gamma=2.2)  # the rendered image is gamma-encoded
    with_cam, sig = refine_corners_edges(
        img, start.corners, start.ids, "DICT_4X4_100", camera=CAM, config=fit
    )
    # a lens without distortion: fitting in pixels is the same fit
    in_px, _ = refine_corners_edges(img, start.corners, start.ids, "DICT_4X4_100", config=fit)
    np.testing.assert_allclose(in_px, with_cam, atol=2e-3)
    truth = CAM.project(marker_object_points(0.12) @ T[:3, :3].T + T[:3, 3])
    assert np.abs(with_cam[0] - truth).max() < 0.1 and 0.0 < sig[0] < 0.2
    # nothing to do, and a marker too small for its inner edges (cells under 3 px): unchanged
    empty, s0 = refine_corners_edges(img, np.zeros((0, 4, 2)), np.zeros(0, int), "DICT_4X4_100")
    assert empty.shape == (0, 4, 2) and s0.shape == (0,)
    tiny = np.array([[[100.0, 100.0], [115.0, 100.0], [115.0, 115.0], [100.0, 115.0]]])
    out, s1 = refine_corners_edges(img, tiny, np.array([11]), "DICT_4X4_100")
    np.testing.assert_array_equal(out, tiny.astype(np.float32))
    assert np.isnan(s1[0])


# ---------------------------------------------------------------- any robot's camera
def _relaid_camera_bag(
    path, *, static, image_topics=("/cam/image_raw/compressed",), infos=("/cam/camera_info",)
):
    """A few room_spin frames re-laid under other frame and topic names (another robot's camera)."""
    from lego_slam.core import data
    from lego_slam.io import open_recording
    from lego_slam.io.writer import BagWriter

    src = open_recording(data.path("bags/room_spin"))
    info = src.camera()
    with BagWriter(path) as w:
        if static:  # else a bag without TF
            w.tf(0.0, static, static=True)
            w.tf(0.0, [("odom", static[0][0], np.eye(4))])
        for stamp, frame in src.image().frames(range(0, 40, 10)):
            ok, jpg = cv2.imencode(".jpg", frame)
            for topic in image_topics:
                w.compressed_image(topic, float(stamp), jpg.tobytes(), frame_id="cam_optical")
            for topic in infos:
                w.camera_info(
                    topic, float(stamp), dataclasses.replace(info, frame_id="cam_optical", topic=topic)
                )
    return path


def _mount(xyz, rpy=(0.0, 0.0, 0.0)):
    from lego_slam.core.geometry import rpy_to_matrix

    return make_transform(rpy_to_matrix(*rpy), np.asarray(xyz, dtype=float))


OPTICAL = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # camera_link → optical (x right, y down, z ahead)


def test_camera_mount_composes_another_robots_chain(tmp_path):
    """base_footprint → base_link → camera_link → cam_optical: the mount is their product, in the base the
    recording's TF names (not a hard-coded base_link); --base-frame picks another."""
    from lego_slam.io import open_recording
    from lego_slam.marker_slam.observe import recording_camera

    chain = [
        ("base_footprint", "base_link", _mount([0.0, 0.0, 0.01])),
        ("base_link", "camera_link", _mount([0.05, 0.02, 0.2], (0.0, 0.1, 0.2))),
        ("camera_link", "cam_optical", make_transform(OPTICAL, np.zeros(3))),
    ]
    rec = open_recording(_relaid_camera_bag(tmp_path / "bag", static=chain))
    expect = chain[0][2] @ chain[1][2] @ chain[2][2]
    np.testing.assert_allclose(camera_mount(rec), expect, atol=1e-9)
    np.testing.assert_allclose(camera_mount(rec, "base_link"), chain[1][2] @ chain[2][2], atol=1e-9)
    cam = recording_camera(rec)
    assert cam.base_frame == "base_footprint" and cam.images.topic == "/cam/image_raw/compressed"
    np.testing.assert_allclose(cam.T_base_cam, expect, atol=1e-9)


def test_a_camera_without_a_chain_is_an_error_naming_both_frames(tmp_path, capsys):
    from lego_slam.cli import main
    from lego_slam.core.errors import RecordingError
    from lego_slam.io import open_recording

    static = [("base_link", "laser", _mount([0.04, 0.0, 0.2]))]  # the camera's frame is not in the tree
    bag = _relaid_camera_bag(tmp_path / "bag", static=static)
    with pytest.raises(RecordingError, match="base frame 'base_link' to the camera frame 'cam_optical'"):
        camera_mount(open_recording(bag))
    assert main(["markers", str(bag), "--out", str(tmp_path / "out"), "--size", "0.12"]) == 2
    err = capsys.readouterr().err
    assert "'base_link'" in err and "'cam_optical'" in err and err.count("\n") == 1
    assert main(["markers", str(bag), "--out", str(tmp_path / "out"), "--base-frame", "nope"]) == 2
    assert "base frame 'nope' is not in the TF tree" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_several_cameras_stop_listing_them(tmp_path, capsys):
    """Two cameras: markers exits 2 listing their topics; --image-topic chooses one and its own camera info
    (the one in its namespace) comes with it; --camera-info-topic overrides."""
    from lego_slam.cli import main
    from lego_slam.io import open_recording
    from lego_slam.marker_slam.observe import recording_camera

    chain = [("base_link", "cam_optical", _mount([0.07, 0.0, 0.16]) @ make_transform(OPTICAL, np.zeros(3)))]
    bag = _relaid_camera_bag(
        tmp_path / "bag",
        static=chain,
        image_topics=("/front/image_raw/compressed", "/front/image_raw", "/rear/image_raw/compressed"),
        infos=("/front/camera_info", "/rear/camera_info"),
    )
    assert main(["markers", str(bag), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "several camera image topics" in err and "/rear/image_raw/compressed" in err
    assert "--image-topic" in err and err.count("\n") == 1
    rec = open_recording(bag)
    cam = recording_camera(rec, "/rear/image_raw/compressed")
    assert rec.camera(image="/rear/image_raw/compressed").topic == "/rear/camera_info"
    assert rec.camera(image="/front/image_raw").topic == "/front/camera_info"
    assert cam.images.topic == "/rear/image_raw/compressed"
    with pytest.raises(Exception, match="several camera info topics.*--camera-info-topic"):
        rec.camera()
    assert recording_camera(rec, "/rear/image_raw/compressed", "/front/camera_info") is not None
    args = ["markers", str(bag), "--out", str(tmp_path / "out"), "--camera-info-topic", "/nope"]
    assert main([*args, "--image-topic", "/front/image_raw"]) == 2
    assert "no camera info topic '/nope'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_cameras_raw_and_compressed_topics_are_one_camera(tmp_path):
    from lego_slam.io import open_recording

    chain = [("base_link", "cam_optical", make_transform(OPTICAL, np.zeros(3)))]
    bag = _relaid_camera_bag(
        tmp_path / "bag", static=chain, image_topics=("/c/image_raw", "/c/image_raw/compressed")
    )
    assert open_recording(bag).image().topic == "/c/image_raw/compressed"


# ---------------------------------------------------------------- the dictionary, when nobody said
def _board(name, ids, shift=0):
    img = np.full((240, 120 * len(ids) + 40), 255, np.uint8)
    for k, i in enumerate(ids):
        x = 30 + 120 * k + shift
        img[60:160, x : x + 100] = cv2.aruco.generateImageMarker(get_dictionary(name), int(i), 100)
    return img


@pytest.mark.parametrize(("printed", "ids", "expect"), [
    ("DICT_5X5_250", [0, 3, 7], "DICT_5X5_50"),  # the family ties: the smallest with room for the ids
    ("DICT_4X4_100", [2, 40, 61], "DICT_4X4_250"),  # id 61: 4X4_100 has no room for twice as many
    ("DICT_6X6_250", [1, 4], "DICT_6X6_50"),
    ("DICT_APRILTAG_36h11", [5, 9], "DICT_APRILTAG_36H11"),
])  # fmt: skip
def test_detect_dictionary_names_the_printed_family(printed, ids, expect):
    from lego_slam.aruco.choose import detect_dictionary

    frames = [_board(printed, ids), _board(printed, ids, shift=3)]  # two neighbouring frames
    choice = detect_dictionary(frames)
    assert choice.name == expect and choice.ids == tuple(sorted(ids)), choice.scores
    assert choice.sightings == len(ids) and choice.frames == 2


def test_detect_dictionary_counts_only_markers_seen_in_both_frames_of_a_pair():
    from lego_slam.aruco.choose import detect_dictionary, sample_pairs

    blank = np.full((240, 400), 255, np.uint8)
    once = [_board("DICT_4X4_50", [1, 2, 3]), blank]  # in one frame only: like a false detection
    with pytest.raises(
        MarkerError, match=r"no ArUco marker of any of \d+ dictionaries seen in 2 sample frames"
    ):
        detect_dictionary(once, source="bag")
    assert sample_pairs(100, 4) == [0, 1, 33, 34, 65, 66, 98, 99]
    assert sample_pairs(1) == [0] and sample_pairs(0) == []


# ---------------------------------------------------------------- lego-slam markers: dictionary and size
def _level_camera_bag(path):
    chain = [("base_link", "cam_optical", _mount([0.07, 0.0, 0.16], (0, -0.035, 0)) @ make_transform(OPTICAL, np.zeros(3)))]  # fmt: skip
    return _relaid_camera_bag(path, static=chain)


def test_markers_refuses_an_unknown_size(tmp_path, capsys):
    """No --size, no --world, no truth.yaml: exit 2 before any detection (a size cannot be seen)."""
    from lego_slam.cli import main

    bag = _level_camera_bag(tmp_path / "bag")
    assert main(["markers", str(bag), "--out", str(tmp_path / "out"), "--dictionary", "DICT_4X4_100"]) == 2
    err = capsys.readouterr().err
    assert "bag: the marker size is not known" in err and "--size" in err and err.count("\n") == 1
    walls = "walls:\n  - {name: w, closed: true, points: [[0, 0], [3, 0], [3, 3], [0, 3]], height: 2}\n"
    (tmp_path / "empty.yaml").write_text(f"name: bare\nstart: [1, 1, 0]\n{walls}")
    assert (
        main(["markers", str(bag), "--out", str(tmp_path / "out"), "--world", str(tmp_path / "empty.yaml")])
        == 2
    )
    assert "the world has no markers" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_markers_takes_size_and_dictionary_from_the_world_or_detects_the_dictionary(tmp_path, capsys):
    import yaml

    from lego_slam.cli import main
    from lego_slam.core import data
    from lego_slam.marker_slam.export import read_markers_yaml

    bag = _level_camera_bag(tmp_path / "bag")
    assert main(["markers", str(bag), "--out", str(tmp_path / "a"), "--size", "0.12", "-q", "--no-bag"]) == 0
    err = capsys.readouterr().err
    assert "ArUco dictionary DICT_4X4_100 detected" in err and err.count("\n") == 1
    a = read_markers_yaml(tmp_path / "a" / "markers.yaml")
    assert a.dictionary == "DICT_4X4_100" and a.size == pytest.approx(0.12) and len(a) >= 3
    world = str(data.path("worlds/room.yaml"))
    assert main(["markers", str(bag), "--out", str(tmp_path / "b"), "--world", world, "-q", "--no-bag"]) == 0
    assert f"marker size 0.12 m and ArUco dictionary DICT_4X4_100 from {world}" in capsys.readouterr().err
    # the simulator's truth.yaml beside the bag names its world
    (bag / "truth.yaml").write_text(yaml.safe_dump({"world": "room.yaml"}))
    assert main(["markers", str(bag), "--out", str(tmp_path / "c"), "-q", "--no-bag"]) == 0
    assert "(the world of bag's truth.yaml)" in capsys.readouterr().err
    np.testing.assert_allclose(read_markers_yaml(tmp_path / "c" / "markers.yaml").T, a.T, atol=1e-9)


def test_a_bag_without_tf_takes_the_camera_as_the_base_and_says_so(tmp_path):
    from lego_slam.core.errors import RecordingError
    from lego_slam.io import open_recording
    from lego_slam.marker_slam.observe import recording_camera

    rec = open_recording(_relaid_camera_bag(tmp_path / "bag", static=[]))
    cam = recording_camera(rec)
    assert cam.T_base_cam is None and "has no TF" in cam.note and "'cam_optical'" in cam.note
    with pytest.raises(RecordingError, match="bag: has no TF: cannot place the camera frame 'cam_optical'"):
        camera_mount(rec)
