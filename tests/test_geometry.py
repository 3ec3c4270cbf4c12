"""Known answers for the shared SE(2)/SE(3) helpers."""

import numpy as np
import pytest

from lego_slam.core import geometry as geo


def test_wrap_angle_range_and_values():
    a = np.linspace(-20, 20, 1001)
    w = geo.wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    assert np.allclose(np.sin(w), np.sin(a)) and np.allclose(np.cos(w), np.cos(a))
    assert geo.wrap_angle(np.pi) == pytest.approx(-np.pi)


def test_compose_inverse_relative_roundtrip():
    rng = np.random.default_rng(0)
    a = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], (50, 3))
    b = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], (50, 3))
    ab = geo.compose(a, b)
    assert np.allclose(geo.relative(a, ab), b)
    assert np.allclose(geo.compose(a, geo.inverse(a)), 0, atol=1e-12)
    # agrees with matrix multiplication
    M = geo.se2_to_matrix(a) @ geo.se2_to_matrix(b)
    assert np.allclose(geo.se2_to_matrix(ab), M)


def test_transform_points_known_answer():
    pts = geo.transform_points([1.0, 2.0, np.pi / 2], [[1.0, 0.0], [0.0, 1.0]])
    assert np.allclose(pts, [[1.0, 3.0], [0.0, 2.0]])


def test_quaternion_matrix_roundtrip_and_yaw():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1
    R = geo.quat_to_matrix(q)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(geo.matrix_to_quat(R), q, atol=1e-9)
    yaw = rng.uniform(-np.pi, np.pi, 100)
    assert np.allclose(geo.yaw_from_quat(geo.quat_from_yaw(yaw)), yaw)


def test_quat_multiply_matches_matrices():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(2, 30, 4))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    assert np.allclose(
        geo.quat_to_matrix(geo.quat_multiply(a, b)), geo.quat_to_matrix(a) @ geo.quat_to_matrix(b)
    )


def test_slerp_halfway_about_z():
    q = geo.slerp(geo.quat_from_yaw(0.0), geo.quat_from_yaw(1.0), 0.5)
    assert geo.yaw_from_quat(q) == pytest.approx(0.5)


def test_rpy_roundtrip_and_se3_inverse():
    rng = np.random.default_rng(3)
    rpy = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], (40, 3))
    R = geo.rpy_to_matrix(*rpy.T)
    assert np.allclose(geo.matrix_to_rpy(R), rpy)
    T = geo.transform_from_pos_quat(rng.normal(size=(40, 3)), geo.matrix_to_quat(R))
    assert np.allclose(T @ geo.invert_transform(T), np.eye(4), atol=1e-12)
    p = rng.normal(size=(40, 3))
    assert np.allclose(geo.se2_from_transform(geo.transform_from_se2(p)), p)
