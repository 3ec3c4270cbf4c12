"""Wheel odometry of a differential-drive robot (day 1 of the report).

* :mod:`.params` — :class:`DiffDriveParams` (wheel radii, track width, ticks), YAML loading;
* :mod:`.diffdrive` — wheel rotations → poses (exact arc, midpoint, Euler), velocities;
* :mod:`.covariance` — first-order pose covariance with wheel-travel noise;
* :mod:`.motion_model` — the odometry motion model of Probabilistic Robotics (sampling, likelihood);
* :mod:`.calibration` — wheel radii and track width from a reference trajectory; UMBmark;
* :mod:`.gyro` — heading from wheels and gyro with bias estimation (Kalman filter);
* :mod:`.self_calibration` — wheel scale and track width online from scan matching.
"""

from __future__ import annotations

from .covariance import WheelNoise, propagate, sample_wheel_noise
from .diffdrive import (
    WheelReadings,
    body_increments,
    compare_integrators,
    integrate,
    local_increments,
    odometry_from_joints,
    odometry_from_wheels,
    ticks_to_radians,
    velocities,
    wheel_increments,
    wheel_positions,
)
from .motion_model import (
    OdometryAlphas,
    decompose,
    motion_model_odometry,
    propagate_particles,
    sample_motion_model_odometry,
)
from .params import DiffDriveParams
from .self_calibration import WheelScale, WheelScaleEstimator, fit_scale

__all__ = [
    "DiffDriveParams",
    "OdometryAlphas",
    "WheelNoise",
    "WheelReadings",
    "WheelScale",
    "WheelScaleEstimator",
    "body_increments",
    "compare_integrators",
    "decompose",
    "fit_scale",
    "integrate",
    "local_increments",
    "motion_model_odometry",
    "odometry_from_joints",
    "odometry_from_wheels",
    "propagate",
    "propagate_particles",
    "sample_motion_model_odometry",
    "sample_wheel_noise",
    "ticks_to_radians",
    "velocities",
    "wheel_increments",
    "wheel_positions",
]
