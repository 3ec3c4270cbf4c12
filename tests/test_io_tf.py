"""TFBuffer: composition through the tree, interpolation, and the errors it raises."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.core.errors import RecordingError
from lego_slam.io import TFBuffer


def _buffer():
    tf = TFBuffer("test.bag")
    tf.add_static("/base_link", "laser", geo.transform_from_se2([0.1, 0.02, np.pi / 2], z=0.2))
    tf.add_static("base_link", "camera_link", geo.transform_from_se2([0.05, 0.0, 0.0], z=0.3))
    stamps = np.array([0.0, 1.0, 2.0])
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, np.pi / 2], [1.0, 1.0, np.pi]])
    tf.add_dynamic("odom", "base_link", stamps, geo.transform_from_se2(poses))
    tf.add_static("map", "odom", geo.transform_from_se2([2.0, -1.0, 0.3]))
    return tf, stamps, poses


def test_compose_and_invert_through_the_tree():
    tf, stamps, poses = _buffer()
    T_map_laser = tf.lookup("map", "laser", 1.0)
    expect = (
        geo.transform_from_se2([2.0, -1.0, 0.3])
        @ geo.transform_from_se2(poses[1])
        @ geo.transform_from_se2([0.1, 0.02, np.pi / 2], z=0.2)
    )
    np.testing.assert_allclose(T_map_laser, expect, atol=1e-12)
    np.testing.assert_allclose(tf.lookup("laser", "map", 1.0), np.linalg.inv(expect), atol=1e-12)
    # sibling frames: only static edges in between, no time needed
    T_cam_laser = tf.lookup("camera_link", "laser")
    np.testing.assert_allclose(T_cam_laser[:3, 3], [0.05, 0.02, -0.1], atol=1e-12)
    np.testing.assert_allclose(tf.lookup("laser", "laser"), np.eye(4))


def test_interpolation_linear_and_slerp():
    tf, *_ = _buffer()
    T = tf.lookup("odom", "base_link", 0.5)
    np.testing.assert_allclose(geo.se2_from_transform(T), [0.5, 0.0, np.pi / 4], atol=1e-12)
    Ts = tf.lookup("odom", "base_link", np.array([0.25, 1.5]))
    assert Ts.shape == (2, 4, 4)
    np.testing.assert_allclose(
        geo.se2_from_transform(Ts), [[0.25, 0, np.pi / 8], [1.0, 0.5, 3 * np.pi / 4]], atol=1e-12
    )


def test_errors_name_the_problem():
    tf, *_ = _buffer()
    with pytest.raises(RecordingError, match="dynamic transform.*pass the time"):
        tf.lookup("odom", "laser")
    with pytest.raises(RecordingError, match="extrapolation"):
        tf.lookup("odom", "laser", 2.5)
    np.testing.assert_allclose(tf.lookup("odom", "base_link", 2.05, tolerance=0.1)[:2, 3], [1.0, 1.0])
    with pytest.raises(RecordingError, match="unknown frame 'nowhere'"):
        tf.lookup("nowhere", "laser")
    tf.add_static("world", "other", np.eye(4))
    with pytest.raises(RecordingError, match="not connected"):
        tf.lookup("other", "laser", 1.0)
    with pytest.raises(RecordingError, match="two parents"):
        tf.add_static("map", "laser", np.eye(4))
    assert tf.frames() == ["base_link", "camera_link", "laser", "map", "odom", "other", "world"]
    assert tf.time_range("odom", "base_link") == (0.0, 2.0)
