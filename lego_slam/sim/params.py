"""Parameter dataclasses of the simulated EV3 robot and its Hokuyo lidar, loadable from YAML.

Two sets of wheel geometry matter for odometry: the *nominal* values the
robot's driver uses to turn encoder ticks into motion (``wheel_radius``,
``track_width``), and the *true* values that move the simulated robot
(nominal × (1 + relative error)).  Their difference is what a student sees as
odometry drift, and what odometry calibration estimates.

Units: metres, seconds, radians unless a field name says otherwise
(``*_deg``).  Mount poses ``[x, y, z, roll, pitch, yaw]`` are of the sensor
frame in ``base_link``.

Examples
--------
>>> r = RobotParams()
>>> round(r.true_wheel_radius_left / r.wheel_radius - 1.0, 4) == r.left_radius_error
True
>>> robot_from_mapping({"track_width": 0.13}, source="x.yaml").track_width
0.13
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from ..core.errors import WorldError

T = TypeVar("T")


@dataclass(frozen=True)
class GyroParams:
    """EV3 gyro sensor (yaw axis only), as the robot driver publishes it on ``/imu``.

    Attributes
    ----------
    rate_hz : float
        Publishing rate (the EV3 driver reads the sensor in its 50 Hz loop).
    bias_deg_s : float
        Constant rate bias at start-up, deg/s (left after the driver's
        calibration at rest).
    bias_walk_deg_s_sqrt_s : float
        Random-walk of the bias, deg/s per sqrt(s).
    noise_deg_s : float
        White rate noise (std, deg/s) before quantisation.
    scale_error : float
        Relative scale-factor error (the EV3 gyro is known to under-count turns).
    rate_resolution_deg_s, angle_resolution_deg : float
        Quantisation of the rate (1 deg/s) and angle (1 deg) outputs.
    frame_id : str
        Frame of the ``/imu`` messages.
    """

    rate_hz: float = 50.0
    bias_deg_s: float = 0.025
    bias_walk_deg_s_sqrt_s: float = 0.003
    noise_deg_s: float = 0.3
    scale_error: float = -0.004
    rate_resolution_deg_s: float = 1.0
    angle_resolution_deg: float = 1.0
    frame_id: str = "imu_link"


@dataclass(frozen=True)
class RobotParams:
    """EV3 differential-drive robot: nominal geometry, true errors, driver rates.

    Attributes
    ----------
    wheel_radius : float
        Nominal wheel radius the driver uses (56 mm LEGO wheel: 0.028 m).
    track_width : float
        Nominal distance between the wheel contact points, metres.
    ticks_per_rev : int
        Encoder resolution of the EV3 large motor (1 degree: 360).
    left_radius_error, right_radius_error, track_error : float
        Relative errors of the true geometry: ``true = nominal * (1 + error)``.
    slip_std : float
        Relative random slip of each wheel (std of a slowly varying
        multiplicative factor on the wheel's ground speed).
    slip_tau : float
        Correlation time of the slip factor, seconds.
    max_speed, max_turn_rate : float
        Teleop speeds (m/s, rad/s) of ``teleop_twist_keyboard``-style driving.
    accel, turn_accel : float
        Acceleration limits of the motor controller (m/s², rad/s²).
    odom_rate_hz, joint_rate_hz : float
        Publishing rates of ``/odom`` (and ``/tf``) and ``/joint_states``.
    stamp_jitter : float
        Std of the header-stamp jitter of every sensor message, seconds.
    base_height : float
        Height of ``base_link`` above the floor, metres (0: ``base_link`` is on
        the floor under the middle of the axle, so sensor mounts are heights
        above the floor).
    gyro_mount : (6,) list
        Pose of ``imu_link`` in ``base_link``.
    gyro : GyroParams
    footprint_radius : float
        Radius of the disc around ``base_link`` that holds the whole robot (wheels,
        brick, lidar), metres: routes keep this far from every wall and obstacle
        (:mod:`lego_slam.sim.routecheck`).
    """

    wheel_radius: float = 0.028
    track_width: float = 0.125
    ticks_per_rev: int = 360
    left_radius_error: float = -0.0105
    right_radius_error: float = -0.010
    track_error: float = 0.025
    slip_std: float = 0.01
    slip_tau: float = 0.5
    max_speed: float = 0.15
    max_turn_rate: float = 0.8
    accel: float = 0.4
    turn_accel: float = 2.0
    odom_rate_hz: float = 30.0
    joint_rate_hz: float = 40.0
    stamp_jitter: float = 0.0015
    base_height: float = 0.0
    gyro_mount: list = field(default_factory=lambda: [-0.02, 0.03, 0.09, 0.0, 0.0, 0.0])
    gyro: GyroParams = field(default_factory=GyroParams)
    footprint_radius: float = 0.1

    @property
    def true_wheel_radius_left(self) -> float:
        return self.wheel_radius * (1.0 + self.left_radius_error)

    @property
    def true_wheel_radius_right(self) -> float:
        return self.wheel_radius * (1.0 + self.right_radius_error)

    @property
    def true_track_width(self) -> float:
        return self.track_width * (1.0 + self.track_error)


@dataclass(frozen=True)
class LidarParams:
    """Hokuyo URG-04LX as published by ``urg_node2`` on ``/scan``.

    The beam layout defaults to the real URG bag in ``../shared/data/rosbag1``
    (681 beams, ±2.0862 rad, 0.02–5.6 m, 10 Hz).

    Attributes
    ----------
    n_beams : int
    angle_min, angle_increment : float
        Radians, counter-clockwise from the laser's +x.
    range_min, range_max : float
        Metres.
    rate_hz : float
        Scans per second.
    scan_time : float
        Duration of one sweep (a full 360° turn of the mirror), seconds.
    noise_abs : float
        Range noise std below 1 m, metres (datasheet: ±10 mm).
    noise_rel : float
        Range noise std as a fraction of range beyond 1 m (datasheet: 1 %).
    grazing_dropout_deg : float
        Incidence angle beyond which returns start to drop out, degrees.
    long_range_dropout : float
        Probability of a dropout at ``range_max`` (linearly rising from 4 m).
    random_dropout : float
        Probability of a dropout on any beam.
    mixed_pixel_prob : float
        Probability that a beam at a depth edge (neighbour more than
        ``mixed_pixel_jump`` metres away) returns a range between the two
        surfaces: the URG's beam footprint straddles both ("veiling" points).
    mixed_pixel_jump : float
        Range jump between neighbouring beams that counts as an edge, metres.
    no_return : str
        How a missing return is written: ``"inf"`` (REP 117 for "nothing
        within range"), ``"nan"``, or ``"zero"``.
    mount : (6,) list
        Pose of ``laser`` in ``base_link`` ``[x, y, z, roll, pitch, yaw]``.
    frame_id : str
    """

    n_beams: int = 681
    angle_min: float = -2.08621382713
    angle_increment: float = 0.00613592332229
    range_min: float = 0.02
    range_max: float = 5.6
    rate_hz: float = 10.0
    scan_time: float = 0.1
    noise_abs: float = 0.01
    noise_rel: float = 0.01
    grazing_dropout_deg: float = 75.0
    long_range_dropout: float = 0.3
    random_dropout: float = 0.002
    mixed_pixel_prob: float = 0.3
    mixed_pixel_jump: float = 0.15
    no_return: str = "inf"
    mount: list = field(default_factory=lambda: [0.04, 0.0, 0.20, 0.0, 0.0, 0.0])
    frame_id: str = "laser"

    @property
    def angles(self) -> np.ndarray:
        """``(n_beams,)`` beam angles, radians."""
        return self.angle_min + self.angle_increment * np.arange(self.n_beams)

    @property
    def angle_max(self) -> float:
        return self.angle_min + self.angle_increment * (self.n_beams - 1)


def dataclass_from_mapping(cls: type[T], mapping: Any, *, source: str, section: str) -> T:
    """Build dataclass ``cls`` from a YAML mapping, rejecting unknown keys and bad types.

    Raises
    ------
    WorldError
        Naming ``source`` (the file) and ``section.field``.
    """
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, dict):
        raise WorldError(f"{source}: '{section}' must be a mapping, got {type(mapping).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise WorldError(f"{source}: unknown field(s) {unknown} in '{section}' (known: {sorted(fields)})")
    kwargs: dict[str, Any] = {}
    defaults = cls()
    for name, value in mapping.items():
        default = getattr(defaults, name)
        where = f"{source}: '{section}.{name}'"
        if dataclasses.is_dataclass(default):
            kwargs[name] = dataclass_from_mapping(
                type(default), value, source=source, section=f"{section}.{name}"
            )
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise WorldError(f"{where} must be true or false, got {value!r}")
            kwargs[name] = value
        elif isinstance(default, int | float):
            if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
                raise WorldError(f"{where} must be a number, got {value!r}")
            if isinstance(default, int) and not isinstance(default, bool) and float(value) != int(value):
                raise WorldError(f"{where} must be an integer, got {value!r}")
            kwargs[name] = type(default)(value)
        elif isinstance(default, list):
            arr = np.asarray(value, dtype=object)
            if arr.shape != (len(default),) or not all(isinstance(v, int | float) for v in value):
                raise WorldError(f"{where} must be a list of {len(default)} numbers, got {value!r}")
            kwargs[name] = [float(v) for v in value]
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise WorldError(f"{where} must be a string, got {value!r}")
            kwargs[name] = value
        else:  # pragma: no cover - every field type is handled above
            kwargs[name] = value
    return cls(**kwargs)


def robot_from_mapping(mapping: Any, *, source: str = "<robot>") -> RobotParams:
    """:class:`RobotParams` from a mapping (the ``robot:`` section of a YAML file)."""
    params = dataclass_from_mapping(RobotParams, mapping, source=source, section="robot")
    _check_positive(
        params,
        ["wheel_radius", "track_width", "ticks_per_rev", "odom_rate_hz", "joint_rate_hz", "footprint_radius"],
        source,
        "robot",
    )
    _check_positive(params.gyro, ["rate_hz"], source, "robot.gyro")
    return params


def lidar_from_mapping(mapping: Any, *, source: str = "<lidar>") -> LidarParams:
    """:class:`LidarParams` from a mapping (the ``lidar:`` section of a YAML file)."""
    params = dataclass_from_mapping(LidarParams, mapping, source=source, section="lidar")
    _check_positive(params, ["n_beams", "angle_increment", "range_max", "rate_hz"], source, "lidar")
    if not 0 <= params.range_min < params.range_max:
        raise WorldError(f"{source}: 'lidar.range_min' must be in [0, range_max)")
    if params.no_return not in ("inf", "nan", "zero"):
        raise WorldError(
            f"{source}: 'lidar.no_return' must be 'inf', 'nan' or 'zero', got {params.no_return!r}"
        )
    return params


def _check_positive(obj: Any, names: list[str], source: str, section: str) -> None:
    for name in names:
        if not getattr(obj, name) > 0:
            raise WorldError(f"{source}: '{section}.{name}' must be positive, got {getattr(obj, name)!r}")


def read_yaml_mapping(path: str | os.PathLike[str]) -> dict:
    """Read a YAML file that must hold a mapping; :class:`WorldError` otherwise."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise WorldError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise WorldError(f"{p}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise WorldError(f"{p}: expected a YAML mapping at the top level, got {type(data).__name__}")
    return data


def to_mapping(params: Any) -> dict:
    """Plain-dict form of a parameter dataclass (for ``truth.yaml``)."""
    return dataclasses.asdict(params)


def load_robot_file(path: str | os.PathLike[str]) -> tuple[RobotParams, LidarParams, dict]:
    """Read a robot YAML file (``robot:``, ``lidar:``, ``camera:`` sections, see ``data/worlds/robots/ev3.yaml``).

    Returns
    -------
    robot : RobotParams
    lidar : LidarParams
    camera : dict
        The raw ``camera:`` mapping (``lego_slam.sim.camera.CameraParams.from_dict`` builds it).

    Examples
    --------
    >>> from lego_slam.core import data
    >>> robot, lidar, camera = load_robot_file(data.path("worlds/robots/ev3.yaml"))
    >>> robot.ticks_per_rev, lidar.n_beams, camera["mount_xyz"]
    (360, 681, [0.07, 0.0, 0.16])
    """
    src = str(path)
    d = read_yaml_mapping(path)
    unknown = sorted(set(d) - {"robot", "lidar", "camera", "name", "description"})
    if unknown:
        raise WorldError(
            f"{src}: unknown top-level field(s) {unknown} (allowed: robot, lidar, camera, name, description)"
        )
    camera = d.get("camera") or {}
    if not isinstance(camera, dict):
        raise WorldError(f"{src}: 'camera' must be a mapping")
    return (
        robot_from_mapping(d.get("robot"), source=src),
        lidar_from_mapping(d.get("lidar"), source=src),
        dict(camera),
    )
