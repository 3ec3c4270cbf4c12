"""Simulated calibration boards: sub-pixel true corners, and the bundled set recovers the true intrinsics."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
import yaml

from lego_slam.camera import CameraModel
from lego_slam.core import data
from lego_slam.core.geometry import make_transform, rpy_to_matrix
from lego_slam.sim.boards import Charuco, Chessboard, render_board, sample_pose, write_calibration_set
from lego_slam.sim.camera import CameraParams

SUBPIX = ((11, 11), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001))


def bundled():
    root = data.path("calibration")
    if not (root / "truth.yaml").exists():
        pytest.fail(
            f"{root}: bundled calibration set missing; run python -m lego_slam.sim.boards --out {root} --seed 0"
        )
    return root, yaml.safe_load((root / "truth.yaml").read_text())


def truth_K(truth):
    return np.array(truth["camera_matrix"]["data"]).reshape(3, 3), np.array(
        truth["distortion_coefficients"]["data"]
    )


def project(obj, T, K, D):
    uv, _ = cv2.projectPoints(obj @ T[:3, :3].T + T[:3, 3], np.zeros(3), np.zeros(3), K, D)
    return uv.reshape(-1, 2)


def chessboard_corners(gray, board):
    ok, c = cv2.findChessboardCorners(gray, board.grid)
    if not ok:
        return None
    return cv2.cornerSubPix(gray, c, *SUBPIX).reshape(-1, 2)


def match_order(found, expected):
    """findChessboardCorners may start at either end of the board (a 180° turn reverses the list)."""
    a, b = np.linalg.norm(found - expected, axis=1), np.linalg.norm(found[::-1] - expected, axis=1)
    return a if a.mean() < b.mean() else b


def test_chessboard_corners_are_subpixel_true():
    p = CameraParams()
    board = Chessboard()
    T = make_transform(rpy_to_matrix(0.35, -0.25, 0.2), [-0.09, -0.05, 0.45])
    img = render_board(board, T, dataclasses.replace(p, supersample=3), np.random.default_rng(0))
    c = chessboard_corners(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), board)
    assert c is not None and len(c) == 54
    err = match_order(c, project(board.object_points(), T, p.K, p.D))
    assert err.max() < 0.25, err.max()
    # a wrong focal length by 0.5 % would show: the test can tell
    wrong = dataclasses.replace(p, fx=p.fx * 1.005, fy=p.fy * 1.005)
    assert match_order(c, project(board.object_points(), T, wrong.K, wrong.D)).max() > 0.5


def test_charuco_texture_matches_opencv_board():
    p = CameraParams()
    board = Charuco()
    T = make_transform(rpy_to_matrix(-0.3, 0.2, 0.1), [-0.1, -0.14, 0.5])
    img = render_board(board, T, dataclasses.replace(p, supersample=3), np.random.default_rng(1), blur=0.4)
    cc, ids, _, mids = cv2.aruco.CharucoDetector(board.board()).detectBoard(
        cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    )
    assert ids is not None and len(ids) == 24 and len(mids) == 17
    expected = project(board.object_points()[ids.ravel()], T, p.K, p.D)
    assert np.linalg.norm(cc.reshape(-1, 2) - expected, axis=1).max() < 0.3


@pytest.mark.slow
def test_sampled_poses_are_hand_held_and_fit_the_image():
    p = CameraParams()
    rng = np.random.default_rng(4)
    board = Chessboard()
    for target in [(60, 50), (580, 430), (320, 240)]:
        T = sample_pose(board, p, rng, target)
        tilt = np.degrees(np.arccos(T[2, 2]))
        assert tilt <= 40.0 + 1e-9
        uv = project(board.object_points(), T, p.K, p.D)
        assert uv.min() > 0 and uv[:, 0].max() < p.width and uv[:, 1].max() < p.height
        assert 0.3 <= np.linalg.norm(T[:3, 3] + T[:3, :3] @ [0.1, 0.0625, 0]) <= 0.6 + 1e-9


def test_write_calibration_set_is_deterministic(tmp_path):
    a = write_calibration_set(tmp_path / "a", CameraParams(), 7, n_chessboard=1, n_charuco=1)
    b = write_calibration_set(tmp_path / "b", CameraParams(), 7, n_chessboard=1, n_charuco=1)
    c = write_calibration_set(tmp_path / "c", CameraParams(), 8, n_chessboard=1, n_charuco=1)
    files = sorted(f.relative_to(a).as_posix() for f in a.rglob("*") if f.is_file())
    assert files == ["README.md", "charuco/charuco_00.jpg", "chessboard/chessboard_00.jpg", "truth.yaml"]
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes()
    assert (a / files[2]).read_bytes() != (c / files[2]).read_bytes()
    model = CameraModel.load(a / "truth.yaml")
    np.testing.assert_allclose(model.K, CameraParams().K)
    np.testing.assert_allclose(model.D.ravel(), CameraParams().D)


def test_bundled_truth_file():
    root, truth = bundled()
    K, D = truth_K(truth)
    views = truth["views"]
    assert truth["boards"]["chessboard"]["spec"] == "chessboard:9x6:0.025"
    assert truth["boards"]["charuco"]["spec"] == "charuco:5x7:0.04:0.02:DICT_6X6_250"
    assert sum(v["board"] == "chessboard" for v in views) >= 12
    assert sum(v["board"] == "charuco" for v in views) >= 10
    for v in views:
        assert (root / v["file"]).is_file()
        assert 0.25 <= v["distance"] <= 0.85 and v["tilt_deg"] <= 40.5
    assert max(v["tilt_deg"] for v in views) > 30  # some strongly tilted views: focal length observable
    model = CameraModel.load(root / "truth.yaml")
    np.testing.assert_allclose(model.K, K)
    assert (model.width, model.height) == (640, 480)


def test_bundled_chessboards_calibrate_to_the_truth():
    root, truth = bundled()
    K, D = truth_K(truth)
    board = Chessboard()
    views = [v for v in truth["views"] if v["board"] == "chessboard"]
    obj, img, pts = [], [], []
    for v in views:
        c = chessboard_corners(cv2.imread(str(root / v["file"]), cv2.IMREAD_GRAYSCALE), board)
        if c is not None:
            obj.append(board.object_points().astype(np.float32))
            img.append(c.astype(np.float32))
            pts.append(c)
            assert (
                match_order(c, project(board.object_points(), np.array(v["T_camera_board"]), K, D)).max()
                < 0.5
            )
    assert len(img) >= 0.8 * len(views)
    rms, K2, D2, _, _ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    assert rms < 0.3
    est = np.array([K2[0, 0], K2[1, 1], K2[0, 2], K2[1, 2]])
    true = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    assert np.all(np.abs(est / true - 1) < 0.005), est
    assert np.all(np.abs(est[:2] / true[:2] - 1) < 0.002), est
    # corners cover the image: every cell of a 3x3 grid holds corners
    a = np.vstack(pts)
    cells = set(zip((a[:, 0] // (640 / 3)).astype(int), (a[:, 1] // (480 / 3)).astype(int)))
    assert len(cells) == 9


def test_bundled_charuco_calibrates_to_the_truth():
    root, truth = bundled()
    K, _ = truth_K(truth)
    board = Charuco()
    det = cv2.aruco.CharucoDetector(board.board())
    obj, img = [], []
    for v in truth["views"]:
        if v["board"] != "charuco":
            continue
        cc, ids, _, _ = det.detectBoard(cv2.imread(str(root / v["file"]), cv2.IMREAD_GRAYSCALE))
        if ids is not None and len(ids) >= 6:
            obj.append(board.object_points()[ids.ravel()].astype(np.float32))
            img.append(cc.astype(np.float32))
    assert len(img) >= 10
    rms, K2, _, _, _ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    assert rms < 0.3
    est = np.array([K2[0, 0], K2[1, 1], K2[0, 2], K2[1, 2]])
    true = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    assert np.all(np.abs(est / true - 1) < 0.005), est
