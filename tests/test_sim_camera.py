"""Simulated D435 colour camera: geometry against cv2.projectPoints, detection realism, occlusion."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from lego_slam.core.errors import MarkerError, WorldError
from lego_slam.core.geometry import make_transform, rpy_to_matrix
from lego_slam.sim import raster
from lego_slam.sim.camera import (
    Blur,
    CameraParams,
    decode_jpeg,
    encode_jpeg,
    motion_blur,
    optics,
    render_frame,
)

DICT = "DICT_4X4_100"
#: marker frame (x right, y up, z towards the viewer) of a marker facing an optical-frame camera
R_FACING = np.column_stack([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])


@dataclass
class Marker:
    id: int
    dictionary: str
    size: float
    T_map_marker: np.ndarray


class FakeWorld:
    """World-like: ``markers`` and ``segments()`` only."""

    def __init__(self, markers, segments=()):
        self.markers = list(markers)
        self._seg = np.asarray(segments, dtype=float).reshape(-1, 4)

    def segments(self):
        return self._seg


def facing_marker(marker_id, x, y, z, yaw=0.0, size=0.12):
    """Marker in front of a camera whose optical frame is ``map`` (T_map_optical = I)."""
    return Marker(marker_id, DICT, size, make_transform(rpy_to_matrix(0, yaw, 0) @ R_FACING, [x, y, z]))


def detector(refine=False):
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_100))
    if refine:
        p = cv2.aruco.DetectorParameters()
        p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        det.setDetectorParameters(p)
    return det


def detect(img, refine=False):
    corners, ids, _ = detector(refine).detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    ids = [] if ids is None else ids.ravel().tolist()
    return dict(zip(ids, (c.reshape(4, 2) for c in corners)))


def true_corners(marker, params):
    h = marker.size / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    P = obj @ marker.T_map_marker[:3, :3].T + marker.T_map_marker[:3, 3]
    uv, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), params.K, params.D)
    return uv.reshape(4, 2)


def test_camera_params_realistic_and_round_trip():
    p = CameraParams()
    assert (p.width, p.height) == (640, 480)
    assert 605 <= p.fx <= 615 and 605 <= p.fy <= 615
    assert 0 < abs(p.cx - 320) < 5 and 0 < abs(p.cy - 240) < 5
    assert np.all(np.abs(p.D[:4]) > 0)
    info = p.to_camera_info(stamp=3.5)
    np.testing.assert_allclose(info.K, p.K)
    np.testing.assert_allclose(info.P[:, :3], p.K)
    assert info.distortion_model == "plumb_bob" and info.frame_id == "camera_color_optical_frame"
    assert CameraParams.from_dict(p.to_dict()) == p
    with pytest.raises(WorldError, match="unknown camera keys"):
        CameraParams.from_dict({"fx": 600.0, "focal": 3}, source="room.yaml")
    with pytest.raises(WorldError, match="mount_xyz"):
        CameraParams.from_dict({"mount_xyz": [0.1, 0.2]})


def test_optical_frame_convention():
    p = CameraParams(mount_rpy=(0.0, 0.0, 0.0))
    R = p.T_base_optical()[:3, :3]
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)  # optical z = forward
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)  # optical x = right
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # optical y = down
    tilted = CameraParams(mount_rpy=(0.0, -0.1, 0.0)).T_base_optical()
    assert tilted[2, 2] == pytest.approx(np.sin(0.1))  # negative pitch looks up


def test_distortion_map_is_the_inverse_of_project_points():
    p = CameraParams()
    opt = optics(p)
    rng = np.random.default_rng(3)
    iu = rng.integers([0, 0], [p.width, p.height], size=(2000, 2))
    iu = np.vstack([iu, [[0, 0], [p.width - 1, 0], [0, p.height - 1], [p.width - 1, p.height - 1]]])
    m = np.stack([opt.map_x[iu[:, 1], iu[:, 0]], opt.map_y[iu[:, 1], iu[:, 0]]], -1).astype(float)
    rays = opt.rays(m[:, 0], m[:, 1])
    uv, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), p.K, p.D)
    assert np.abs(uv.reshape(-1, 2) - iu).max() < 0.01
    # the canvas holds every sampled position
    assert opt.map_x.min() > 1 and opt.map_x.max() < opt.size[0] - 2
    assert opt.map_y.min() > 1 and opt.map_y.max() < opt.size[1] - 2


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (0.3, 0.18, 0.35), (-0.38, -0.2, -0.45)])
def test_rendered_corners_match_project_points(pose):
    """Frontal-ish marker at 1 m, centre and near the image corners (where distortion is largest)."""
    p = dataclasses.replace(CameraParams(), read_noise=0.0, shot_noise=0.0)
    m = facing_marker(7, pose[0], pose[1], 1.0, yaw=pose[2], size=0.15)
    img = render_frame(FakeWorld([m]), np.eye(4), p, np.random.default_rng(0), blur=0.0)
    found = detect(img, refine=True)
    assert 7 in found
    err = np.linalg.norm(found[7] - true_corners(m, p), axis=1)
    assert err.max() < 0.75, err
    # away from the centre, ignoring the distortion would be off by more than the tolerance
    if pose[0] != 0.0:
        pinhole = dataclasses.replace(p, distortion=(0.0, 0.0, 0.0, 0.0, 0.0))
        assert np.linalg.norm(found[7] - true_corners(m, pinhole), axis=1).max() > 1.5


def detection_rate(dist, angle_deg, n=8, seed=0):
    p = CameraParams()
    rng = np.random.default_rng(seed)
    hits = 0
    for k in range(n):
        x, y = rng.uniform(-0.2, 0.2) * dist, rng.uniform(-0.1, 0.1) * dist
        yaw = np.radians(angle_deg) * (1 if k % 2 else -1)
        m = facing_marker(k, x, y, dist, yaw=yaw, size=0.12)
        img = decode_jpeg(encode_jpeg(render_frame(FakeWorld([m]), np.eye(4), p, rng), p.jpeg_quality))
        hits += k in detect(img)
    return hits / n


@pytest.mark.slow
def test_detection_realism_distance_and_grazing_angle():
    """12 cm markers: always found at 1 m, mostly at 2 m and 20°, rarely at 5 m or at 80° (seeds 0-4 give
    far 0-0.5, grazing 0-0.4)."""
    near = detection_rate(1.0, 0.0)
    mid = detection_rate(2.0, 20.0)
    far = detection_rate(5.0, 0.0, n=12)
    grazing = detection_rate(1.0, 80.0, n=12)
    assert near == 1.0
    assert mid >= 0.75
    assert far <= 0.5
    assert grazing <= 0.5


def room_with_partition():
    """Robot at (0, 0) looking along +x; wall at x = 2.2; partition at x = 1.1 hiding y in [-0.3, 0.3]."""
    walls = [[2.2, -2.0, 2.2, 2.0]]
    partition = [[1.1, -0.3, 1.1, 0.3]]
    R_wall = np.column_stack([[0, -1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]])  # on x = 2.2, facing -x
    hidden = Marker(1, DICT, 0.12, make_transform(R_wall, [2.2, 0.0, 0.2]))
    visible = Marker(2, DICT, 0.12, make_transform(R_wall, [2.2, 0.9, 0.2]))
    return walls, partition, hidden, visible


def camera_pose():
    p = CameraParams(mount_rpy=(0.0, 0.0, 0.0), mount_xyz=(0.0, 0.0, 0.2))
    return p, p.T_base_optical()


def test_occlusion_by_partition():
    walls, partition, hidden, visible = room_with_partition()
    p, T = camera_pose()
    rng = np.random.default_rng
    with_part = render_frame(FakeWorld([hidden, visible], walls + partition), T, p, rng(1), blur=0.0)
    without = render_frame(FakeWorld([hidden, visible], walls), T, p, rng(1), blur=0.0)
    assert set(detect(without)) == {1, 2}
    assert set(detect(with_part)) == {2}
    # where the hidden marker would be, the partition is seen: the picture equals the one without marker
    no_marker = render_frame(FakeWorld([visible], walls + partition), T, p, rng(1), blur=0.0)
    np.testing.assert_array_equal(with_part, no_marker)


def test_culling_behind_camera_and_back_faces():
    walls, _, hidden, visible = room_with_partition()
    p, T = camera_pose()
    behind = Marker(
        3,
        DICT,
        0.12,
        make_transform(np.diag([-1.0, 1.0, -1.0]) @ hidden.T_map_marker[:3, :3], [-1.0, 0, 0.2]),
    )
    back = Marker(
        4,
        DICT,
        0.12,
        make_transform(hidden.T_map_marker[:3, :3] @ np.diag([-1.0, 1.0, -1.0]), [2.0, 0.2, 0.2]),
    )
    rng = np.random.default_rng
    a = render_frame(FakeWorld([behind, back], walls), T, p, rng(5))
    b = render_frame(FakeWorld([], walls), T, p, rng(5))
    np.testing.assert_array_equal(a, b)


def test_deterministic_and_seed_dependent():
    walls, _, hidden, visible = room_with_partition()
    p, T = camera_pose()
    world = FakeWorld([hidden, visible], walls)
    a = render_frame(world, T, p, np.random.default_rng(11))
    b = render_frame(world, T, p, np.random.default_rng(11))
    c = render_frame(world, T, p, np.random.default_rng(12))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a.astype(int) - c.astype(int)).mean() > 0.5
    assert a.dtype == np.uint8 and a.shape == (480, 640, 3)


def test_exposure_and_noise_levels():
    walls, _, _, _ = room_with_partition()
    p, T = camera_pose()
    world = FakeWorld([], walls)
    mid = render_frame(world, T, p, np.random.default_rng(0)).astype(float)
    dark = render_frame(world, T, p, np.random.default_rng(0), exposure=0.3).astype(float)
    assert dark.mean() < 0.75 * mid.mean()
    # flat wall patch: noise of a few grey levels, like a webcam-class sensor indoors
    flat = mid[40:100, 280:360] - cv2.GaussianBlur(mid, (0, 0), 4)[40:100, 280:360]
    assert 1.0 < flat.std() < 6.0


def test_motion_blur_from_turning():
    p = CameraParams()
    b = motion_blur(p, [0.0, -1.0, 0.0])  # turning left at 1 rad/s: the scene streaks rightwards
    assert b.motion_length == pytest.approx(p.fx * p.exposure_time)
    assert b.motion_angle == pytest.approx(0.0)
    walls, _, hidden, visible = room_with_partition()
    _, T = camera_pose()
    world = FakeWorld([hidden, visible], walls)
    streak = render_frame(world, T, p, np.random.default_rng(0), blur=Blur(0.5, 25.0, 0.0))
    assert len(detect(streak)) < len(detect(render_frame(world, T, p, np.random.default_rng(0))))


def test_jpeg_round_trip_and_bad_dictionary():
    img = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    data = encode_jpeg(img, 90)
    assert data[:2] == b"\xff\xd8"
    assert decode_jpeg(data).shape == img.shape
    with pytest.raises(MarkerError, match="DICT_9X9"):
        raster.marker_texture("DICT_9X9_50", 1)
    with pytest.raises(MarkerError, match="outside dictionary"):
        raster.marker_texture(DICT, 100)


class HeightWorld(FakeWorld):
    def __init__(self, markers, segments, heights):
        super().__init__(markers, segments)
        self._h = np.asarray(heights, dtype=float)

    def segment_heights(self):
        return self._h


def test_low_obstacles_hide_only_what_is_behind_and_below_their_top():
    walls, partition, hidden, visible = room_with_partition()
    p, T = camera_pose()  # camera 0.2 m above the floor, marker centres at 0.2 m
    rng = np.random.default_rng  # no defocus: detection is the yardstick here, not the difficulty
    low = render_frame(HeightWorld([hidden, visible], walls + partition, [2.5, 0.05]), T, p, rng(0), blur=0.0)
    tall = render_frame(HeightWorld([hidden, visible], walls + partition, [2.5, 0.6]), T, p, rng(0), blur=0.0)
    assert set(detect(low)) == {1, 2}  # a 5 cm strip on the floor hides nothing
    assert set(detect(tall)) == {2}
    # a marker high on the back wall is seen over the 0.6 m partition (camera tilted up a little)
    R_wall = hidden.T_map_marker[:3, :3]
    high = Marker(3, DICT, 0.12, make_transform(R_wall, [2.2, 0.0, 1.25]))
    up = CameraParams(mount_rpy=(0.0, -0.15, 0.0), mount_xyz=(0.0, 0.0, 0.2))
    img = render_frame(
        HeightWorld([hidden, high], walls + partition, [2.5, 0.6]), up.T_base_optical(), up, rng(3), blur=0.0
    )
    assert set(detect(img)) == {3}
    img = render_frame(
        HeightWorld([hidden, high], walls + partition, [2.5, 2.5]), up.T_base_optical(), up, rng(3), blur=0.0
    )
    assert set(detect(img)) == set()
    with pytest.raises(WorldError, match="heights"):
        render_frame(HeightWorld([], walls + partition, [2.5]), T, p, rng(0))
