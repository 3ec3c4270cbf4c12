"""lego_slam.icp.scan: beam filtering, mount offsets, downsampling and normals, against known answers."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.core.errors import RegistrationError
from lego_slam.icp.scan import (
    mount_pose,
    normals_from_beams,
    normals_pca,
    ranges_to_points,
    scan_points,
    stride_downsample,
    to_base,
    valid_beams,
    voxel_downsample,
)
from lego_slam.io.types import ScanStream


def _stream() -> ScanStream:
    angles = np.linspace(-np.pi / 2, np.pi / 2, 5)
    ranges = np.array(
        [[1.0, np.nan, np.inf, 0.0, 2.0], [0.05, 3.0, 9.0, 4.0, -1.0]],
        dtype=np.float32,
    )
    return ScanStream(stamps=np.array([0.0, 0.1]), ranges=ranges, angles=angles, range_min=0.1, range_max=5.0)


def test_invalid_beams_dropped_and_geometry_exact():
    s = _stream()
    pts, idx = ranges_to_points(s.ranges[0], s.angles, s.range_min, s.range_max, return_index=True)
    assert idx.tolist() == [0, 4]  # NaN, inf and 0 dropped
    np.testing.assert_allclose(pts, [[0.0, -1.0], [0.0, 2.0]], atol=1e-12)
    pts1, idx1 = ranges_to_points(s.ranges[1], s.angles, s.range_min, s.range_max, return_index=True)
    assert idx1.tolist() == [1, 3]  # below range_min, beyond range_max, negative dropped
    np.testing.assert_allclose(np.linalg.norm(pts1, axis=1), [3.0, 4.0], rtol=1e-6)
    # the mask agrees with ScanStream.valid
    assert (valid_beams(s.ranges, s.range_min, s.range_max) == s.valid()).all()


def test_mount_offset_from_pose_and_transform_agree():
    pts = np.array([[1.0, 0.0], [0.0, 1.0]])
    pose = np.array([0.1, -0.05, np.pi / 2])
    T = geo.transform_from_se2(pose, z=0.2)
    np.testing.assert_allclose(mount_pose(T), pose, atol=1e-12)
    np.testing.assert_allclose(to_base(pts, pose), to_base(pts, T), atol=1e-12)
    # laser turned 90° left and 0.1 m ahead: its +x beam points along base +y
    np.testing.assert_allclose(to_base(pts, pose)[0], [0.1, 0.95], atol=1e-12)
    with pytest.raises(ValueError, match="mount"):
        mount_pose(np.eye(2))


def test_scan_points_applies_mount():
    s = _stream()
    base = scan_points(s, 0, mount=[1.0, 0.0, 0.0])
    np.testing.assert_allclose(base, [[1.0, -1.0], [1.0, 2.0]], atol=1e-6)


def test_voxel_downsample_centroids_and_stride():
    pts = np.array([[0.01, 0.01], [0.09, 0.05], [0.5, 0.5], [0.52, 0.58], [-0.01, 0.0]])
    out = voxel_downsample(pts, 0.1)
    # three occupied cells, ordered by their first point; centroids exact
    np.testing.assert_allclose(out, [[0.05, 0.03], [0.51, 0.54], [-0.01, 0.0]], atol=1e-12)
    assert stride_downsample(np.arange(20).reshape(10, 2), 3).shape == (4, 2)
    with pytest.raises(ValueError):
        stride_downsample(pts, 0)


def test_normals_on_a_wall_face_the_sensor():
    # a wall y = 2, seen from the origin, and a wall x = -1
    x = np.linspace(-1.0, 1.0, 41)
    wall = np.column_stack([x, np.full_like(x, 2.0)])
    for normals, ok in (normals_pca(wall, 5), normals_from_beams(wall)):
        assert ok.all()
        np.testing.assert_allclose(normals, np.tile([0.0, -1.0], (len(wall), 1)), atol=1e-9)
    y = np.linspace(-1.0, 1.0, 21)
    side = np.column_stack([np.full_like(y, -1.0), y])
    n, ok = normals_pca(side, 5)
    np.testing.assert_allclose(n, np.tile([1.0, 0.0], (len(side), 1)), atol=1e-9)


def test_normals_of_a_circle_are_radial_and_gaps_respected():
    t = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    circle = 3.0 * np.column_stack([np.cos(t), np.sin(t)])
    n, ok = normals_pca(circle, 5)
    assert ok.all()
    np.testing.assert_allclose(n, -circle / 3.0, atol=1e-4)
    # two points far from everything: no usable beam normal
    pts = np.array([[0.0, 1.0], [0.0, 5.0], [0.0, 9.0]])
    _, ok = normals_from_beams(pts, max_gap=0.5)
    assert not ok.any()
    with pytest.raises(RegistrationError):
        normals_pca(pts[:2])
