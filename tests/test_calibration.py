"""lego_slam.calibration and ``lego-slam calibrate``: real photos with published results,
rendered boards with known intrinsics, and every kind of bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lego_slam.calibration import (
    CharucoSpec,
    ChessboardSpec,
    calibrate,
    coverage,
    detect_views,
    image_files,
    parse_board,
    parse_flags,
)
from lego_slam.camera import CameraModel
from lego_slam.cli import main
from lego_slam.core.errors import CalibrationError
from lego_slam.core.geometry import make_transform

TRUTH = CameraModel(
    np.array([[520.0, 0, 322.0], [0, 518.0, 238.0], [0, 0, 1]]), [-0.28, 0.09, 0.001, -0.0005, 0.0], 640, 480
)


def pixel_rays(cam):
    """(H*W, 3) ray of every pixel, row by row (exact inverse of the distortion)."""
    vv, uu = np.mgrid[0 : cam.height, 0 : cam.width]
    return cam.rays(np.stack([uu.ravel(), vv.ravel()], 1).astype(np.float64), unit=False)


def render_chessboard(cam, rays, T_cam_board, cols, rows, square, texels=24):
    """Image of a chessboard (``cols x rows`` inner corners) seen through ``cam`` with its distortion.

    Every pixel's ray (``rays = pixel_rays(cam)``) is cut with the board plane
    and the board texture is sampled there.
    """
    h, w = cam.height, cam.width
    R, t = T_cam_board[:3, :3], T_cam_board[:3, 3]
    o, d = -R.T @ t, rays @ R
    s = -o[2] / d[:, 2]
    xy = o[:2] + s[:, None] * d[:, :2]
    nx, ny = cols + 3, rows + 3
    tex = np.full((ny * texels, nx * texels), 255, np.uint8)
    for j in range(1, ny - 1):
        for i in range(1, nx - 1):
            if (i + j) % 2 == 0:
                tex[j * texels : (j + 1) * texels, i * texels : (i + 1) * texels] = 0
    tex = cv2.GaussianBlur(tex, (0, 0), texels / 20)
    mx = (xy[:, 0] / square + 2) * texels - 0.5  # inner corner (0, 0) at texel edge 2 * texels
    my = (xy[:, 1] / square + 2) * texels - 0.5
    mx[s <= 0] = -1e4
    maps = [m.reshape(h, w).astype(np.float32) for m in (mx, my)]
    return cv2.remap(tex, *maps, cv2.INTER_LINEAR, borderValue=128)


def board_poses(n, cols, rows, square, rng):
    """``n`` varied board poses whose centres spread over the image."""
    centre = np.array([(cols - 1) / 2 * square, (rows - 1) / 2 * square, 0.0])
    out = []
    for k in range(n):
        R = cv2.Rodrigues(np.radians([rng.uniform(-35, 35), rng.uniform(-35, 35), rng.uniform(-15, 15)]))[0]
        u, v = (110 + 420 * ((k * 0.618) % 1.0), 90 + 300 * ((k * 0.382 + 0.3) % 1.0))
        z = rng.uniform(0.4, 0.55)
        c = TRUTH.rays(np.array([[u, v]]), unit=False)[0] * z
        out.append(make_transform(R, c - R @ centre))
    return out


@pytest.fixture(scope="module")
def synthetic_images():
    rng = np.random.default_rng(42)
    imgs = []
    rays = pixel_rays(TRUTH)
    for k, T in enumerate(board_poses(11, 9, 6, 0.025, rng)):
        img = render_chessboard(TRUTH, rays, T, 9, 6, 0.025).astype(np.float64)
        img = np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
        imgs.append((f"view{k:02d}", img))
    return imgs


# --- real photographs -------------------------------------------------------------------------


def test_opencv_left_images_match_published(shared_data):
    folder = shared_data("opencv/calib_chessboard")
    r = calibrate(folder, "chessboard:9x6:0.025", reject_factor=None)
    assert len(r.used) == 13 and not r.rejected
    assert r.rms <= 0.42
    assert abs(r.camera.fx / 535.9 - 1) < 0.005 and abs(r.camera.fy / 535.9 - 1) < 0.005
    assert np.hypot(r.camera.cx - 342.3, r.camera.cy - 235.6) < 2.0
    # the per-view errors follow OpenCV's published ones (left02 is by far the worst)
    published = CameraModel.load(folder / "left_intrinsics.yml")
    assert max(r.per_view_errors, key=r.per_view_errors.get) == "left02.jpg"
    # with OpenCV's flags the published intrinsics come back to 0.05 %
    same = calibrate(folder, "chessboard:9x6:0.025", flags="FIX_ASPECT_RATIO", reject_factor=None)
    assert same.camera.fx == same.camera.fy
    np.testing.assert_allclose(same.K, published.K, rtol=5e-4)
    np.testing.assert_allclose(same.D[:2], published.D[:2], atol=0.01)
    # and so do the published per-view errors (same order: sorted file names)
    fs = cv2.FileStorage(str(folder / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    pub = fs.getNode("per_view_reprojection_errors").mat().ravel()
    fs.release()
    ratio = np.array(list(same.per_view_errors.values())) / pub
    assert abs(np.median(ratio) - 1) < 0.02 and np.all(np.abs(ratio - 1) < 0.25), ratio


def test_outlier_view_rejected(shared_data):
    r = calibrate(shared_data("opencv/calib_chessboard"), "chessboard:9x6:0.025")
    assert list(r.rejected) == ["left02.jpg"] and "outlier view" in r.rejected["left02.jpg"]
    assert len(r.used) == 12 and r.rms < 0.25 and r.rounds == 2
    assert max(r.per_view_errors.values()) < 3 * np.median(list(r.per_view_errors.values()))
    assert abs(r.camera.fx / 535.9 - 1) < 0.005 and np.hypot(r.camera.cx - 342.3, r.camera.cy - 235.6) < 2.0
    assert r.outlier_views[0].name == "left02.jpg"


def test_opencv_charuco_images(shared_data):
    folder = shared_data("opencv/charuco")
    r = calibrate(folder, "charuco:5x7:0.04:0.02:DICT_6X6_250")
    assert len(r.used) == 4 and r.rms <= 0.25
    assert abs(r.camera.fx / 452.5 - 1) < 0.03
    published = CameraModel.load(folder / "tutorial_camera_charuco.yml")
    assert abs(r.camera.cx - published.cx) < 3 and abs(r.camera.cy - published.cy) < 5
    assert all(len(v) == 24 and v.ids is not None for v in r.views)  # every inner corner of the 5x7 board


# --- rendered boards with known intrinsics -------------------------------------------------------


def test_synthetic_boards_recover_truth(synthetic_images):
    r = calibrate(synthetic_images, "chessboard:9x6:0.025")
    assert len(r.used) >= 9 and r.rms < 0.2
    for got, want in [
        (r.camera.fx, TRUTH.fx),
        (r.camera.fy, TRUTH.fy),
        (r.camera.cx, TRUTH.cx),
        (r.camera.cy, TRUTH.cy),
    ]:
        assert abs(got / want - 1) < 0.005, (got, want)
    assert abs(r.D[0] - TRUTH.D[0]) < 0.02
    # the recovered model projects like the true one over the whole image
    u, v = np.meshgrid(np.linspace(0, 639, 9), np.linspace(0, 479, 7))
    px = np.stack([u.ravel(), v.ravel()], 1)
    assert np.abs(r.camera.project(TRUTH.rays(px)) - px).max() < 1.0
    assert 0.6 < coverage(r.views, r.camera.size) <= 1.0


@pytest.mark.slow
def test_coverage_plot(synthetic_images):
    import matplotlib

    matplotlib.use("Agg")
    from lego_slam.viz.camera import plot_coverage, plot_view_errors

    r = calibrate(synthetic_images, "chessboard:9x6:0.025")
    fig = plot_coverage(r.views, r.camera.size)
    n_points = sum(len(line.get_xdata()) for line in fig.axes[0].lines)
    assert n_points == sum(len(v) for v in r.views) == 54 * len(r.used)
    assert "coverage" in fig.axes[0].get_title()
    fig2 = plot_view_errors(r)
    assert len(fig2.axes[0].patches) == len(r.used)


# --- board specs ---------------------------------------------------------------------------------


def test_parse_board():
    assert parse_board("chessboard:9x6:0.025") == ChessboardSpec(9, 6, 0.025)
    c = parse_board("charuco:5x7:0.04:0.02:6x6_250")
    assert c == CharucoSpec(5, 7, 0.04, 0.02, "DICT_6X6_250") and c.n_corners == 24
    assert parse_board("charuco:6x8:0.04:0.03:DICT_5X5_100:legacy").legacy
    np.testing.assert_allclose(ChessboardSpec(9, 6, 0.025).object_points()[10], [0.025, 0.025, 0.0])


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("chessboard:9x6", "expected chessboard:COLSxROWS:SQUARE"),
        ("chessboard:9by6:0.025", "two integers"),
        ("chessboard:9x6:-1", "positive"),
        ("chessboard:9x6:abc", "not a number"),
        ("chessboard:1x6:0.02", "at least 2x2"),
        ("charuco:5x7:0.04:0.02", "expected charuco:"),
        ("charuco:5x7:0.02:0.04:DICT_6X6_250", "smaller than square"),
        ("charuco:5x7:0.04:0.02:DICT_6X6_999", "unknown ArUco dictionary 'DICT_6X6_999'"),
        ("charuco:12x12:0.04:0.02:DICT_4X4_50", "has 50 markers, the board needs 72"),
        ("circles:4x11:0.02", "unknown board kind 'circles'"),
    ],
)
def test_bad_board_specs(spec, match):
    with pytest.raises(CalibrationError, match=match):
        parse_board(spec)


def test_parse_flags():
    assert parse_flags("FIX_ASPECT_RATIO, CALIB_ZERO_TANGENT_DIST") == (
        cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST
    )
    assert parse_flags(None) == 0 and parse_flags(7) == 7
    with pytest.raises(CalibrationError, match="FIX_EVERYTHING"):
        parse_flags("FIX_EVERYTHING")


# --- bad input --------------------------------------------------------------------------------


def test_no_board_anywhere(synthetic_images):
    blank = [(f"blank{k}.png", np.full((480, 640), 200, np.uint8)) for k in range(3)]
    with pytest.raises(
        CalibrationError, match="no chessboard:9x6:0.025 found in any of the 3 images.*blank0.png"
    ):
        calibrate(blank, "chessboard:9x6:0.025")
    # the right images with the wrong board: said the same way
    with pytest.raises(
        CalibrationError, match="no chessboard:7x5:0.03 found.*view00: no 7x5 chessboard found"
    ):
        calibrate(synthetic_images[:1], "chessboard:7x5:0.03")


def test_too_few_views(synthetic_images):
    imgs = synthetic_images[:2] + [("empty.png", np.zeros((480, 640), np.uint8))]
    with pytest.raises(
        CalibrationError, match=r"only 2 usable view\(s\).*need at least 3.*empty.png: no 9x6"
    ):
        calibrate(imgs, "chessboard:9x6:0.025")


def test_mixed_sizes(synthetic_images):
    small = ("small.png", cv2.resize(synthetic_images[0][1], (320, 240)))
    with pytest.raises(CalibrationError, match="differ in size.*640x480: view00.*320x240: small.png"):
        detect_views(synthetic_images[:4] + [small], "chessboard:9x6:0.025")


def test_files_and_unreadable_images(tmp_path, synthetic_images):
    for name, img in synthetic_images[:4]:
        cv2.imwrite(str(tmp_path / f"{name}.png"), img)
    (tmp_path / "notes.txt").write_text("not an image")
    (tmp_path / "broken.png").write_bytes(b"not a png")
    r = calibrate(tmp_path, "chessboard:9x6:0.025")
    assert r.used == [f"view{k:02d}.png" for k in range(4)]  # sorted, .txt ignored
    assert r.rejected == {"broken.png": "not a readable image"}
    with pytest.raises(CalibrationError, match="missing: no such image file or folder"):
        calibrate(tmp_path / "missing", "chessboard:9x6:0.025")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(CalibrationError, match="empty: folder holds no images"):
        calibrate(empty, "chessboard:9x6:0.025")


# --- command line -------------------------------------------------------------------------------


def test_cli_calibrate(tmp_path, capsys, synthetic_images):
    images = tmp_path / "images"
    images.mkdir()
    for name, img in synthetic_images:
        cv2.imwrite(str(images / f"{name}.png"), img)
    out = tmp_path / "out" / "camera.yaml"  # beside the images: an output inside an input folder is refused
    cov = tmp_path / "coverage.png"
    rc = main(
        [
            "calibrate",
            str(images),
            "--board",
            "chessboard:9x6:0.025",
            "--out",
            str(out),
            "--coverage",
            str(cov),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "RMS reprojection error" in text and "fx " in text
    cam = CameraModel.load(out)
    assert abs(cam.fx / TRUTH.fx - 1) < 0.005 and cov.stat().st_size > 10_000


def test_cli_errors(tmp_path, capsys, shared_data):
    out = tmp_path / "camera.yaml"
    rc = main(
        [
            "calibrate",
            str(shared_data("opencv/charuco")),
            "--board",
            "charuco:5x7:0.04:0.02:DICT_X",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "unknown ArUco dictionary 'DICT_X'" in err
    rc = main(
        [
            "calibrate",
            str(shared_data("opencv/charuco")),
            "--board",
            "chessboard:9x6:0.025",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "img_00.jpg: no 9x6 chessboard found" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("folder", "spec"),
    [("chessboard", "chessboard:9x6:0.025"), ("charuco", "charuco:5x7:0.04:0.02:DICT_6X6_250")],
)
def test_bundled_simulated_boards_recover_truth(folder, spec):
    """data/calibration: the simulator's D435 (its truth.yaml is itself a ROS calibration file)."""
    from lego_slam.core import data

    truth = CameraModel.load(data.path("calibration/truth.yaml"))
    r = calibrate(data.path(f"calibration/{folder}"), spec)
    assert not r.rejected and r.rms < 0.2
    c = r.camera
    for got, want in [(c.fx, truth.fx), (c.fy, truth.fy), (c.cx, truth.cx), (c.cy, truth.cy)]:
        assert abs(got / want - 1) < 0.005, (got, want)
    u, v = np.meshgrid(np.linspace(20, 619, 9), np.linspace(20, 459, 7))
    px = np.stack([u.ravel(), v.ravel()], 1)
    assert np.abs(c.project(truth.rays(px)) - px).max() < 1.5  # the lens model agrees across the image


def test_charuco_views_with_too_few_corners_are_named():
    from lego_slam.core import data

    files = image_files(data.path("calibration/charuco"))[:4]
    imgs = [(f.name, cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)) for f in files]
    part = imgs[0][1].copy()
    found, _ = detect_views([imgs[0]], "charuco:5x7:0.04:0.02:DICT_6X6_250")
    u, v = found[0].image_points.mean(axis=0).astype(int)
    keep = np.zeros_like(part, bool)
    keep[v - 25 : v + 25, u - 25 : u + 25] = True  # a small window: one or two markers
    part[~keep] = 255
    more = [("part.png", part), ("blank.png", np.full_like(part, 255))]
    views, failed = detect_views(imgs[1:] + more, "charuco:5x7:0.04:0.02:DICT_6X6_250")
    assert len(views) == 3
    assert failed["blank.png"] == "no ChArUco board found"
    assert "ChArUco corners from" in failed["part.png"] and "need 6" in failed["part.png"]
