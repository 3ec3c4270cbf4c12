"""SE(2) and SE(3) geometry shared by the whole kit.

Conventions
-----------
* A 2D pose is an array ``[x, y, yaw]`` (metres, metres, radians): the pose of
  a child frame in a parent frame.  Stacks of poses have shape ``(..., 3)``.
* ``compose(a, b)`` is ``a ⊕ b``: the pose ``b``, given in frame ``a``,
  expressed in ``a``'s parent frame.
* Quaternions are ``[qx, qy, qz, qw]`` (ROS and TUM order), unit length.
* 3D transforms are ``(..., 4, 4)`` homogeneous matrices ``T_parent_child``
  that map child-frame points into the parent frame.

Nobody in the kit writes their own ``wrap_angle``: it lives here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------- angles
def wrap_angle(angle: ArrayLike) -> FloatArray | float:
    """Wrap angles to ``[-pi, pi)``.

    Examples
    --------
    >>> round(float(wrap_angle(3 * np.pi / 2)), 6)
    -1.570796
    """
    a = np.asarray(angle, dtype=float)
    out = (a + np.pi) % (2.0 * np.pi) - np.pi
    return float(out) if out.ndim == 0 else out


def rot2(theta: ArrayLike) -> FloatArray:
    """2×2 rotation matrices for angles ``theta`` (shape ``(...,)`` → ``(..., 2, 2)``)."""
    t = np.asarray(theta, dtype=float)
    c, s = np.cos(t), np.sin(t)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


# ----------------------------------------------------------------------------- SE(2)
def compose(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a ⊕ b`` for 2D poses of shape ``(..., 3)`` (broadcasting).

    Examples
    --------
    >>> compose([1.0, 0.0, np.pi / 2], [1.0, 0.0, 0.0]).round(6).tolist()
    [1.0, 1.0, 1.570796]
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    yaw = wrap_angle(a[..., 2] + b[..., 2])
    return np.stack(np.broadcast_arrays(x, y, yaw), -1)


def inverse(p: ArrayLike) -> FloatArray:
    """Inverse of 2D poses ``(..., 3)``: ``compose(p, inverse(p)) == 0``."""
    p = np.asarray(p, dtype=float)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = -c * p[..., 0] - s * p[..., 1]
    y = s * p[..., 0] - c * p[..., 1]
    return np.stack([x, y, wrap_angle(-p[..., 2])], -1)


def relative(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Pose of ``b`` in the frame of ``a``: ``inverse(a) ⊕ b`` (shape ``(..., 3)``)."""
    return compose(inverse(a), b)


def transform_points(pose: ArrayLike, points: ArrayLike) -> FloatArray:
    """Map child-frame points ``(N, 2)`` into the parent frame of ``pose`` ``[x, y, yaw]``."""
    pose = np.asarray(pose, dtype=float)
    pts = np.asarray(points, dtype=float)
    R = rot2(pose[2])
    return pts @ R.T + pose[:2]


def se2_to_matrix(p: ArrayLike) -> FloatArray:
    """2D poses ``(..., 3)`` → homogeneous matrices ``(..., 3, 3)``."""
    p = np.asarray(p, dtype=float)
    out = np.zeros(p.shape[:-1] + (3, 3))
    out[..., :2, :2] = rot2(p[..., 2])
    out[..., :2, 2] = p[..., :2]
    out[..., 2, 2] = 1.0
    return out


def matrix_to_se2(m: ArrayLike) -> FloatArray:
    """Homogeneous matrices ``(..., 3, 3)`` → 2D poses ``(..., 3)``."""
    m = np.asarray(m, dtype=float)
    yaw = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([m[..., 0, 2], m[..., 1, 2], yaw], -1)


# ----------------------------------------------------------------------------- quaternions
def quat_from_yaw(yaw: ArrayLike) -> FloatArray:
    """Quaternions ``(..., 4)`` ``[qx, qy, qz, qw]`` of rotations about +z by ``yaw``."""
    y = np.asarray(yaw, dtype=float) / 2.0
    z = np.zeros_like(y)
    return np.stack([z, z, np.sin(y), np.cos(y)], -1)


def yaw_from_quat(q: ArrayLike) -> FloatArray | float:
    """Heading (rotation about +z, radians) of quaternions ``(..., 4)`` ``[qx, qy, qz, qw]``."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return float(out) if out.ndim == 0 else out


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Unit quaternions ``(..., 4)`` ``[qx, qy, qz, qw]`` → rotation matrices ``(..., 3, 3)``."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat(R: ArrayLike) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` → unit quaternions ``(..., 4)`` with ``qw >= 0``.

    Uses the largest-diagonal branch for numerical stability.
    """
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    q = np.empty((R.shape[0], 4))
    tr = np.trace(R, axis1=1, axis2=2)
    diag = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2], tr], -1)
    k = np.argmax(diag, axis=1)
    for i in range(R.shape[0]):
        m = R[i]
        if k[i] == 3:
            s = 2.0 * np.sqrt(max(1.0 + tr[i], 1e-300))
            q[i] = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
        elif k[i] == 0:
            s = 2.0 * np.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 1e-300))
            q[i] = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
        elif k[i] == 1:
            s = 2.0 * np.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 1e-300))
            q[i] = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 1e-300))
            q[i] = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(shape + (4,))


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of quaternions ``(..., 4)`` ``[qx, qy, qz, qw]``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        -1,
    )


def slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> FloatArray:
    """Spherical interpolation between quaternions ``(..., 4)`` at fractions ``t`` in [0, 1]."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-9
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rpy_to_matrix(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Rotation matrices ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (ROS fixed-axis RPY), shape ``(..., 3, 3)``."""
    r, p, y = (np.asarray(v, dtype=float) for v in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )


def matrix_to_rpy(R: ArrayLike) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` → ``(..., 3)`` roll, pitch, yaw (inverse of :func:`rpy_to_matrix`)."""
    R = np.asarray(R, dtype=float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], -1)


# ----------------------------------------------------------------------------- SE(3)
def make_transform(R: ArrayLike | None = None, t: ArrayLike | None = None) -> FloatArray:
    """4×4 homogeneous transform from a rotation ``(3, 3)`` and a translation ``(3,)``."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=float)
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def invert_transform(T: ArrayLike) -> FloatArray:
    """Inverse of rigid transforms ``(..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def transform_from_pos_quat(position: ArrayLike, quat: ArrayLike) -> FloatArray:
    """Transforms ``(..., 4, 4)`` from positions ``(..., 3)`` and quaternions ``(..., 4)`` xyzw."""
    p = np.asarray(position, dtype=float)
    q = np.asarray(quat, dtype=float)
    T = np.zeros(np.broadcast_shapes(p.shape[:-1], q.shape[:-1]) + (4, 4))
    T[..., :3, :3] = quat_to_matrix(q)
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def pos_quat_from_transform(T: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Positions ``(..., 3)`` and quaternions ``(..., 4)`` xyzw of transforms ``(..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    return T[..., :3, 3].copy(), matrix_to_quat(T[..., :3, :3])


def transform_from_se2(pose: ArrayLike, z: float = 0.0) -> FloatArray:
    """Planar poses ``(..., 3)`` → 3D transforms ``(..., 4, 4)`` at height ``z``."""
    p = np.asarray(pose, dtype=float)
    T = np.zeros(p.shape[:-1] + (4, 4))
    T[..., :2, :2] = rot2(p[..., 2])
    T[..., 2, 2] = 1.0
    T[..., 0, 3] = p[..., 0]
    T[..., 1, 3] = p[..., 1]
    T[..., 2, 3] = z
    T[..., 3, 3] = 1.0
    return T


def se2_from_transform(T: ArrayLike) -> FloatArray:
    """Project 3D transforms ``(..., 4, 4)`` onto the plane: ``[x, y, yaw]`` ``(..., 3)``."""
    T = np.asarray(T, dtype=float)
    yaw = np.arctan2(T[..., 1, 0], T[..., 0, 0])
    return np.stack([T[..., 0, 3], T[..., 1, 3], yaw], -1)


def rotation_angle(R: ArrayLike) -> FloatArray | float:
    """Angle (radians, ``[0, pi]``) of rotation matrices ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=float)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    out = np.arccos(np.clip(c, -1.0, 1.0))
    return float(out) if out.ndim == 0 else out
