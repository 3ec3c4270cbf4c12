"""lego_slam.camera: files (ROS and OpenCV YAML), CameraInfo, projection, undistortion."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from lego_slam.camera import CameraModel
from lego_slam.core.errors import CalibrationError
from lego_slam.io.types import CameraInfo

# The example file of ROS's camera_calibration_parsers documentation (values as written by the calibrator).
ROS_YAML = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [423.4, 0, 309.2, 0, 424.1, 240.7, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.36, 0.122, 0.0012, -0.0009, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [320.1, 0, 305.5, 0, 0, 370.2, 241.3, 0, 0, 0, 1, 0]
"""


def _left_camera(shared_data) -> CameraModel:
    return CameraModel.load(shared_data("opencv/calib_chessboard/left_intrinsics.yml"))


def test_ros_yaml_read(tmp_path):
    p = tmp_path / "cam.yaml"
    p.write_text(ROS_YAML)
    cam = CameraModel.load(p)
    assert cam.size == (640, 480) and cam.name == "narrow_stereo"
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (423.4, 424.1, 309.2, 240.7)
    np.testing.assert_array_equal(cam.D, [-0.36, 0.122, 0.0012, -0.0009, 0])
    assert cam.projection[0, 0] == 320.1 and cam.projection[1, 2] == 241.3
    assert cam.frame_id == "camera_color_optical_frame"


def test_ros_yaml_round_trip_and_layout(tmp_path, shared_data):
    cam = _left_camera(shared_data)
    out = cam.save(tmp_path / "sub" / "camera.yaml")
    doc = yaml.safe_load(out.read_text())
    # exactly the keys camera_info_manager reads, with rows/cols/data matrices
    assert list(doc) == [
        "image_width",
        "image_height",
        "camera_name",
        "camera_matrix",
        "distortion_model",
        "distortion_coefficients",
        "rectification_matrix",
        "projection_matrix",
    ]
    assert (doc["camera_matrix"]["rows"], doc["camera_matrix"]["cols"]) == (3, 3)
    assert (doc["distortion_coefficients"]["rows"], doc["distortion_coefficients"]["cols"]) == (1, 5)
    assert len(doc["projection_matrix"]["data"]) == 12
    back = CameraModel.load(out)
    np.testing.assert_array_equal(back.K, cam.K)
    np.testing.assert_array_equal(back.D, cam.D)
    np.testing.assert_allclose(back.projection, cam.projection)
    assert [p.name for p in out.parent.iterdir()] == ["camera.yaml"]  # no temporary left behind


def test_opencv_yaml_matches_published(shared_data):
    cam = _left_camera(shared_data)
    assert cam.size == (640, 480)
    np.testing.assert_allclose(
        [cam.fx, cam.fy, cam.cx, cam.cy], [535.916, 535.916, 342.283, 235.571], atol=1e-3
    )
    np.testing.assert_allclose(cam.D, [-0.26637, -0.03859, 0.001783, -0.000281, 0.23839], atol=1e-5)


def test_opencv_yaml_without_size(shared_data):
    path = shared_data("opencv/aruco/tutorial_camera_params.yml")
    with pytest.raises(CalibrationError, match="image size"):
        CameraModel.load(path)
    cam = CameraModel.load(path, size=(640, 480))
    assert cam.fx == pytest.approx(628.158) and cam.cy == pytest.approx(260.908)


def test_camera_info_round_trip(shared_data):
    cam = _left_camera(shared_data)
    info = cam.to_camera_info(stamp=3.5)
    assert isinstance(info, CameraInfo) and info.P.shape == (3, 4) and info.stamp == 3.5
    back = CameraModel.from_camera_info(info)
    np.testing.assert_array_equal(back.K, cam.K)
    np.testing.assert_array_equal(back.D, cam.D)
    assert back.size == cam.size and back.frame_id == info.frame_id
    # a driver that publishes an all-zero P (uncalibrated) gets one computed
    raw = CameraInfo(640, 480, cam.K, cam.D, P=np.zeros((3, 4)), R=np.zeros((3, 3)))
    fallback = CameraModel.from_camera_info(raw)
    np.testing.assert_array_equal(fallback.R, np.eye(3))
    np.testing.assert_allclose(fallback.projection[:, :3], cam.optimal_matrix(0.0))


def test_project_matches_plumb_bob_formula(shared_data):
    cam = _left_camera(shared_data)
    k1, k2, p1, p2, k3 = cam.D
    pts = np.array([[0.3, -0.2, 1.5], [-0.4, 0.25, 2.0], [0.0, 0.0, 1.0]])
    x, y = pts[:, 0] / pts[:, 2], pts[:, 1] / pts[:, 2]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    expected = np.stack([cam.fx * xd + cam.cx, cam.fy * yd + cam.cy], axis=1)
    np.testing.assert_allclose(cam.project(pts), expected, atol=1e-9)


def test_back_projection_inverts_projection(shared_data):
    cam = _left_camera(shared_data)
    u, v = np.meshgrid(np.linspace(5, 634, 12), np.linspace(5, 474, 9))
    px = np.stack([u.ravel(), v.ravel()], axis=1)
    rays = cam.rays(px)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0)
    np.testing.assert_allclose(cam.project(rays * 2.7), px, atol=1e-6)


def test_undistort_moves_a_dot_where_undistort_points_says(shared_data):
    cam = _left_camera(shared_data)
    src = np.array([[40.0, 50.0], [600.0, 430.0], [320.0, 240.0]])
    for alpha in (None, 0.0, 1.0):
        for p in src:
            img = np.zeros((480, 640), np.float32)
            img[int(p[1]) - 1 : int(p[1]) + 2, int(p[0]) - 1 : int(p[0]) + 2] = 1.0
            und = cam.undistort(img, alpha=alpha)
            if und.sum() < 1.0:  # cropped away (alpha = 0 keeps only the valid centre)
                assert alpha is not None and alpha < 1
                continue
            vv, uu = np.mgrid[0:480, 0:640]
            centroid = np.array([(uu * und).sum(), (vv * und).sum()]) / und.sum()
            np.testing.assert_allclose(centroid, cam.undistort_points(p, alpha=alpha)[0], atol=0.35)
    m1 = cam.undistort_maps(0.5)
    assert cam.undistort_maps(0.5)[0] is m1[0]  # cached, not recomputed


def test_alpha_trades_crop_for_borders(shared_data):
    cam = _left_camera(shared_data)  # barrel distortion (k1 < 0)
    k0, k1 = cam.optimal_matrix(0.0), cam.optimal_matrix(1.0)
    assert k1[0, 0] < k0[0, 0]  # alpha = 1 zooms out to keep every source pixel
    img = np.full((480, 640), 255, np.uint8)
    assert (cam.undistort(img, alpha=1.0) == 0).mean() > 0.02  # black borders appear
    assert (cam.undistort(img, alpha=0.0)[5:-5, 5:-5] == 0).mean() == 0.0


def test_rectified_camera_has_no_distortion(shared_data):
    cam = _left_camera(shared_data)
    rect = cam.rectified()
    np.testing.assert_array_equal(rect.D, np.zeros(5))
    np.testing.assert_allclose(rect.K, cam.projection[:, :3])
    px = np.array([[100.0, 80.0]])
    # the rectified pixel of a raw pixel back-projects to the same ray
    np.testing.assert_allclose(rect.rays(cam.undistort_points(px)), cam.rays(px), atol=1e-9)


def test_bad_input(tmp_path):
    with pytest.raises(CalibrationError, match="distortion model 'fisheye'"):
        CameraModel(np.eye(3), np.zeros(4), 10, 10, distortion_model="fisheye")
    with pytest.raises(CalibrationError, match="focal"):
        CameraModel(np.zeros((3, 3)), np.zeros(5), 10, 10)
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_width: 640\nfoo: 1\n")
    with pytest.raises(CalibrationError, match="bad.yaml.*camera_matrix"):
        CameraModel.load(bad)
    bad.write_text(
        ROS_YAML.replace("rows: 3\n  cols: 3\n  data: [423.4, 0,", "rows: 3\n  cols: 3\n  data: [")
    )
    with pytest.raises(CalibrationError, match="malformed"):
        CameraModel.load(bad)
    with pytest.raises(CalibrationError, match="missing.yaml"):
        CameraModel.load(tmp_path / "missing.yaml")
    cam = CameraModel(np.diag([100.0, 100.0, 1.0]), np.zeros(5), 64, 48)
    with pytest.raises(CalibrationError, match="32x24"):
        cam.undistort(np.zeros((24, 32), np.uint8))


def test_rational_polynomial_model(tmp_path):
    D = [0.1, -0.2, 0.001, -0.0005, 0.01, 0.05, -0.1, 0.02]
    cam = CameraModel(
        np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), D, 640, 480, "rational_polynomial"
    )
    u, v = np.meshgrid(np.linspace(0, 639, 7), np.linspace(0, 479, 5))
    px = np.stack([u.ravel(), v.ravel()], 1)
    np.testing.assert_allclose(cam.project(cam.rays(px)), px, atol=1e-6)
    back = CameraModel.load(cam.save(tmp_path / "r.yaml"))
    assert back.distortion_model == "rational_polynomial" and back.D.tolist() == D


def test_distortion_field_plot(shared_data):
    import matplotlib

    matplotlib.use("Agg")
    from lego_slam.viz.camera import plot_distortion_field

    cam = _left_camera(shared_data)
    fig = plot_distortion_field(cam, step=80)
    q = fig.axes[0].collections[0]
    d = np.hypot(q.U, q.V)
    assert (
        len(d) == 8 * 6 and d.max() > 10 * d.min()
    )  # barrel distortion: small at the centre, large at the corners
    assert f"max {d.max():.1f} px" in fig.axes[0].get_title()


def test_camera_info_without_distortion_under_another_model_name():
    info = CameraInfo(
        640, 480, np.diag([600.0, 600.0, 1.0]), np.zeros(5), distortion_model="inverse_brown_conrady"
    )
    cam = CameraModel.from_camera_info(info)
    assert cam.distortion_model == "plumb_bob" and not cam.D.any()
    with pytest.raises(CalibrationError, match="inverse_brown_conrady"):
        CameraModel.from_camera_info(CameraInfo(640, 480, info.K, np.full(5, 0.1), "inverse_brown_conrady"))
