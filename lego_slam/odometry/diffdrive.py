"""Differential-drive odometry: wheel rotations → robot poses.

Between two encoder readings the left and right wheels turn by ``dφ_L``,
``dφ_R`` (radians); their contact points roll ``d_L = r_L dφ_L`` and
``d_R = r_R dφ_R``.  The robot's centre (midway between the wheels) moves
``ds = (d_R + d_L)/2`` along an arc while its heading turns by
``dθ = (d_R − d_L)/b`` (track width ``b``).  Integration methods:

``"exact"``
    the robot followed the arc exactly (constant wheel speeds during the
    step): ``Δ = [ds·sin(dθ)/dθ, ds·(1 − cos dθ)/dθ, dθ]`` in the frame of the
    previous pose; exact for any constant-velocity step;
``"midpoint"``
    a straight chord along the mean heading ``θ + dθ/2`` (second order);
``"euler"``
    a straight step along the *old* heading (first order): the error grows
    with ``ds·dθ`` per step, i.e. with turning and with slow sampling.

Frames: poses ``[x, y, yaw]`` of ``base_link`` in ``odom`` (metres, radians),
x forward, y left, yaw counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import geometry as geo
from ..core.errors import RecordingError
from ..core.trajectory import Trajectory
from .params import DiffDriveParams

METHODS = ("exact", "midpoint", "euler")


@dataclass(frozen=True)
class WheelReadings:
    """The wheel encoder readings of a run: the input of the wheel odometry.

    Attributes
    ----------
    stamps : (N,) float
        Seconds.
    positions : (N, 2) float
        Cumulative ``[left, right]`` wheel positions: radians, or encoder
        ticks with ``units="ticks"``.
    units : {"rad", "ticks"}
        Units of ``positions``.

    Examples
    --------
    >>> wheels = WheelReadings(np.array([0.0, 0.1]), np.array([[0.0, 0.0], [1.0, 1.0]]))
    >>> odometry_from_wheels(wheels).se2[-1].round(3).tolist()
    [0.028, 0.0, 0.0]
    """

    stamps: np.ndarray
    positions: np.ndarray
    units: str = "rad"

    @classmethod
    def from_joints(
        cls, joints, left: str = "left_wheel_joint", right: str = "right_wheel_joint"
    ) -> WheelReadings:
        """The two wheel columns of a :class:`~lego_slam.io.types.JointStateStream` (see :func:`wheel_positions`)."""
        return cls(joints.stamps, wheel_positions(joints, left, right), joints.units)


def ticks_to_radians(ticks: np.ndarray, ticks_per_rev: float) -> np.ndarray:
    """Encoder counts → wheel angle in radians (``2π·ticks/ticks_per_rev``)."""
    return 2.0 * np.pi * np.asarray(ticks, dtype=float) / float(ticks_per_rev)


def wheel_increments(
    positions: np.ndarray, params: DiffDriveParams | None = None, *, units: str = "rad"
) -> np.ndarray:
    """Per-step wheel rotations from wheel positions.

    Parameters
    ----------
    positions : (N, 2) float
        ``[left, right]`` joint positions: radians, or encoder ticks with ``units="ticks"``.
    params : DiffDriveParams
        Needed for ``units="ticks"`` (``ticks_per_rev``).

    Returns
    -------
    (N-1, 2) float, radians
    """
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"wheel positions must be (N, 2) [left, right], got shape {pos.shape}")
    d = np.diff(pos, axis=0)
    if units == "ticks":
        return ticks_to_radians(d, (params or DiffDriveParams()).ticks_per_rev)
    if units != "rad":
        raise ValueError(f"units must be 'rad' or 'ticks', got {units!r}")
    return d


def body_increments(dphi: np.ndarray, params: DiffDriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Wheel rotations ``(K, 2)`` rad → arc length ``ds`` (m) and heading change ``dθ`` (rad), each ``(K,)``."""
    dphi = np.asarray(dphi, dtype=float).reshape(-1, 2)
    dl = params.wheel_radius_left * dphi[:, 0]
    dr = params.wheel_radius_right * dphi[:, 1]
    return 0.5 * (dr + dl), (dr - dl) / params.track_width


def _sinc_terms(dth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sin(x)/x`` and ``(1 − cos x)/x`` with their series near 0."""
    small = np.abs(dth) < 1e-4
    safe = np.where(small, 1.0, dth)
    a = np.where(small, 1.0 - dth**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, dth / 2.0 - dth**3 / 24.0, (1.0 - np.cos(safe)) / safe)
    return a, b


def local_increments(ds: np.ndarray, dth: np.ndarray, method: str = "exact") -> np.ndarray:
    """Motion of each step in the frame of the pose before it, ``(K, 3)`` ``[dx, dy, dθ]``.

    Examples
    --------
    >>> # a quarter circle of radius 1 m, in one step
    >>> local_increments(np.array([np.pi / 2]), np.array([np.pi / 2])).round(9).tolist()
    [[1.0, 1.0, 1.570796327]]
    """
    ds = np.asarray(ds, dtype=float)
    dth = np.asarray(dth, dtype=float)
    if method == "exact":
        a, b = _sinc_terms(dth)
        return np.stack([ds * a, ds * b, dth], -1)
    if method == "midpoint":
        return np.stack([ds * np.cos(dth / 2), ds * np.sin(dth / 2), dth], -1)
    if method == "euler":
        return np.stack([ds, np.zeros_like(ds), dth], -1)
    raise ValueError(f"unknown integration method {method!r}; use one of {METHODS}")


def integrate(
    ds: np.ndarray, dth: np.ndarray, *, pose0: np.ndarray | None = None, method: str = "exact"
) -> np.ndarray:
    """Chain per-step motions into poses.

    Parameters
    ----------
    ds, dth : (K,) float
        Arc lengths (m) and heading changes (rad) of each step.
    pose0 : (3,) float, optional
        Start pose ``[x, y, yaw]`` (default the origin).
    method : {"exact", "midpoint", "euler"}

    Returns
    -------
    (K+1, 3) float
        Poses; row 0 is ``pose0``.  Headings are continuous (not wrapped) so
        that a spin of many turns keeps its count; wrap with
        :func:`lego_slam.core.geometry.wrap_angle` when needed.
    """
    inc = local_increments(ds, dth, method)
    p0 = np.zeros(3) if pose0 is None else np.asarray(pose0, dtype=float).reshape(3)
    theta = p0[2] + np.concatenate([[0.0], np.cumsum(inc[:, 2])])
    c, s = np.cos(theta[:-1]), np.sin(theta[:-1])
    dx = c * inc[:, 0] - s * inc[:, 1]
    dy = s * inc[:, 0] + c * inc[:, 1]
    x = p0[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = p0[1] + np.concatenate([[0.0], np.cumsum(dy)])
    return np.column_stack([x, y, theta])


def velocities(stamps: np.ndarray, ds: np.ndarray, dth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed (m/s) and yaw rate (rad/s) of each step ``(K,)`` from stamps ``(K+1,)``.

    Steps with non-positive duration get NaN.
    """
    dt = np.diff(np.asarray(stamps, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = dt > 0
        v = np.where(ok, ds / np.where(ok, dt, 1.0), np.nan)
        w = np.where(ok, dth / np.where(ok, dt, 1.0), np.nan)
    return v, w


@dataclass(frozen=True)
class IntegratorComparison:
    """How far the approximate integrators drift from the exact arc.

    Attributes
    ----------
    exact, midpoint, euler : (K+1, 3) poses
    euler_error, midpoint_error : (K+1,) float, metres — position distance to ``exact``
    """

    exact: np.ndarray
    midpoint: np.ndarray
    euler: np.ndarray
    euler_error: np.ndarray
    midpoint_error: np.ndarray

    def summary(self) -> dict[str, float]:
        return {
            "euler_final_m": float(self.euler_error[-1]),
            "euler_max_m": float(self.euler_error.max()),
            "midpoint_final_m": float(self.midpoint_error[-1]),
            "midpoint_max_m": float(self.midpoint_error.max()),
        }


def compare_integrators(ds: np.ndarray, dth: np.ndarray) -> IntegratorComparison:
    """Integrate the same steps exactly, by midpoint and by Euler, and measure the differences."""
    ex = integrate(ds, dth, method="exact")
    mp = integrate(ds, dth, method="midpoint")
    eu = integrate(ds, dth, method="euler")
    return IntegratorComparison(
        ex,
        mp,
        eu,
        np.linalg.norm(eu[:, :2] - ex[:, :2], axis=1),
        np.linalg.norm(mp[:, :2] - ex[:, :2], axis=1),
    )


def odometry_from_wheels(
    wheels: WheelReadings,
    params: DiffDriveParams | None = None,
    *,
    method: str = "exact",
    pose0: np.ndarray | None = None,
    name: str = "wheel odometry",
) -> Trajectory:
    """Wheel odometry trajectory from wheel positions.

    Parameters
    ----------
    wheels : WheelReadings
        Stamps (seconds) and ``[left, right]`` wheel positions (radians or ticks).
    params : DiffDriveParams
        Default: the EV3 nominal geometry.
    method : {"exact", "midpoint", "euler"}
        Integration of each step (see the module docstring).
    pose0 : (3,) float, optional
        Start pose ``[x, y, yaw]`` (default the origin).

    Returns
    -------
    Trajectory
        Frame ``odom``, child ``base_link``; the parameters in ``meta``.
    """
    params = params or DiffDriveParams()
    ds, dth = body_increments(wheel_increments(wheels.positions, params, units=wheels.units), params)
    poses = integrate(ds, dth, pose0=pose0, method=method)
    traj = Trajectory.from_se2(wheels.stamps, poses, frame_id="odom", child_frame_id="base_link", name=name)
    traj.meta.update(params=params.to_dict(), method=method)
    return traj


def wheel_positions(joints, left: str = "left_wheel_joint", right: str = "right_wheel_joint") -> np.ndarray:
    """``(N, 2)`` ``[left, right]`` columns of a :class:`~lego_slam.io.types.JointStateStream`.

    Raises
    ------
    RecordingError
        A wheel joint is missing (the message lists the joints present).
    """
    try:
        il, ir = joints.column(left), joints.column(right)
    except KeyError as exc:
        raise RecordingError(f"{joints.topic}: {exc.args[0]}") from None
    return np.column_stack([joints.positions[:, il], joints.positions[:, ir]])


def odometry_from_joints(
    joints,
    params: DiffDriveParams | None = None,
    *,
    method: str = "exact",
    left: str = "left_wheel_joint",
    right: str = "right_wheel_joint",
    name: str = "wheel odometry",
) -> Trajectory:
    """Wheel odometry from a joint-state stream (radians or ticks, per its ``units``)."""
    wheels = WheelReadings.from_joints(joints, left, right)
    return odometry_from_wheels(wheels, params, method=method, name=name)


def wrap_heading(poses: np.ndarray) -> np.ndarray:
    """Poses ``(N, 3)`` with headings wrapped to ``[-π, π)``."""
    out = np.array(poses, dtype=float)
    out[:, 2] = geo.wrap_angle(out[:, 2])
    return out
