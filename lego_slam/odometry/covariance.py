"""How uncertain is wheel odometry?  First-order covariance propagation.

Each step's wheel travel ``d_L``, ``d_R`` (metres) is modelled as true
travel plus independent zero-mean noise whose *variance grows with the
distance rolled* (Siegwart & Nourbakhsh, ch. 5):
``Σ_u = diag(k_L |d_L|, k_R |d_R|)`` with ``k`` in metres (m² per metre).
The pose covariance follows the midpoint motion model linearised about the
estimate:

``Σ' = F_x Σ F_xᵀ + F_u Σ_u F_uᵀ``

with ``F_x = ∂pose'/∂pose`` and ``F_u = ∂pose'/∂[d_L, d_R]``.  The heading
uncertainty makes the lateral uncertainty grow faster than the longitudinal
one: the ellipses stretch across the path ("banana" clouds when sampled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import DiffDriveParams


@dataclass(frozen=True)
class WheelNoise:
    """Per-metre variance of the left and right wheel travel (m²/m)."""

    k_left: float = 1e-4
    k_right: float = 1e-4


def step_jacobians(
    pose: np.ndarray, d_left: float, d_right: float, track_width: float
) -> tuple[np.ndarray, np.ndarray]:
    """``F_x`` (3×3) and ``F_u`` (3×2, columns ``[d_L, d_R]``) of the midpoint step at ``pose``."""
    ds = 0.5 * (d_left + d_right)
    dth = (d_right - d_left) / track_width
    tm = pose[2] + 0.5 * dth
    c, s = np.cos(tm), np.sin(tm)
    Fx = np.array([[1.0, 0.0, -ds * s], [0.0, 1.0, ds * c], [0.0, 0.0, 1.0]])
    q = ds / (2.0 * track_width)
    Fu = np.array(
        [
            [0.5 * c + q * s, 0.5 * c - q * s],
            [0.5 * s - q * c, 0.5 * s + q * c],
            [-1.0 / track_width, 1.0 / track_width],
        ]
    )
    return Fx, Fu


def propagate(
    dphi: np.ndarray,
    params: DiffDriveParams,
    noise: WheelNoise | None = None,
    *,
    pose0: np.ndarray | None = None,
    cov0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate wheel rotations with the midpoint model and propagate the pose covariance.

    Parameters
    ----------
    dphi : (K, 2) float
        Wheel rotations ``[left, right]`` per step, radians.
    params : DiffDriveParams
    noise : WheelNoise
    pose0 : (3,) float, optional
    cov0 : (3, 3) float, optional
        Initial covariance (default zero).

    Returns
    -------
    poses : (K+1, 3) float — ``[x, y, yaw]``, metres/radians, odom frame
    covs : (K+1, 3, 3) float — covariance of each pose (m², m·rad, rad²)
    """
    noise = noise or WheelNoise()
    dphi = np.asarray(dphi, dtype=float).reshape(-1, 2)
    d = dphi * [params.wheel_radius_left, params.wheel_radius_right]
    k = len(d)
    poses = np.zeros((k + 1, 3))
    covs = np.zeros((k + 1, 3, 3))
    poses[0] = np.zeros(3) if pose0 is None else np.asarray(pose0, dtype=float)
    covs[0] = np.zeros((3, 3)) if cov0 is None else np.asarray(cov0, dtype=float)
    b = params.track_width
    for i in range(k):
        dl, dr = d[i]
        Fx, Fu = step_jacobians(poses[i], dl, dr, b)
        Q = np.diag([noise.k_left * abs(dl), noise.k_right * abs(dr)])
        covs[i + 1] = Fx @ covs[i] @ Fx.T + Fu @ Q @ Fu.T
        ds, dth = 0.5 * (dl + dr), (dr - dl) / b
        tm = poses[i, 2] + 0.5 * dth
        poses[i + 1] = poses[i] + [ds * np.cos(tm), ds * np.sin(tm), dth]
    return poses, covs


def sample_wheel_noise(
    dphi: np.ndarray,
    params: DiffDriveParams,
    noise: WheelNoise,
    n_samples: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Monte-Carlo counterpart of :func:`propagate`: final poses ``(n_samples, 3)``.

    Every sample perturbs each step's wheel travel by ``N(0, k|d|)`` and
    integrates with the same midpoint model.
    """
    dphi = np.asarray(dphi, dtype=float).reshape(-1, 2)
    d = dphi * [params.wheel_radius_left, params.wheel_radius_right]
    sd = np.sqrt(np.abs(d) * [noise.k_left, noise.k_right])
    pose = np.zeros((n_samples, 3))
    b = params.track_width
    for i in range(len(d)):
        dd = d[i] + sd[i] * rng.standard_normal((n_samples, 2))
        ds, dth = 0.5 * (dd[:, 0] + dd[:, 1]), (dd[:, 1] - dd[:, 0]) / b
        tm = pose[:, 2] + 0.5 * dth
        pose = pose + np.column_stack([ds * np.cos(tm), ds * np.sin(tm), dth])
    return pose
