"""Run a scenario and write it as a ROS 2 bag, with the topics and frames of the real robot.

=============================================  ==========================  ===========  =======
topic                                          type (Jazzy)                frame        rate
=============================================  ==========================  ===========  =======
``/scan``                                      sensor_msgs/LaserScan       laser        10 Hz
``/joint_states``                              sensor_msgs/JointState      –            40 Hz
``/odom``                                      nav_msgs/Odometry           odom         30 Hz
``/imu``                                       sensor_msgs/Imu             imu_link     50 Hz
``/tf``                                        tf2_msgs/TFMessage          odom         30 Hz
``/tf_static``                                 tf2_msgs/TFMessage          base_link    once
``/camera/camera/color/image_raw/compressed``  sensor_msgs/CompressedImage optical      5–15 Hz
``/camera/camera/color/camera_info``           sensor_msgs/CameraInfo      optical      5–15 Hz
``/ground_truth``                              geometry_msgs/PoseStamped   map          50 Hz
=============================================  ==========================  ===========  =======

Every sensor has its own clock phase and a little stamp jitter.  ``/odom``
and ``/tf`` are what the EV3 driver computes from the quantised encoder
counts with the *nominal* geometry.  ``map → odom`` is not published (that
is what SLAM estimates); ``truth.yaml`` beside the bag holds it, the true and
nominal parameters, the seed and the command.

The streams come from :func:`lego_slam.sim.simulation.simulate` (same seed,
same message data); this module only writes them.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..core import geometry as geo
from ..core.atomic import write_text
from ..core.errors import LegoSlamError
from ..io.writer import BagWriter
from .lidar import URG_TIME_INCREMENT
from .params import to_mapping
from .simulation import BAG_START, Simulation, gyro_error, odometry_error, simulate
from .world import World

__all__ = [
    "BAG_START",
    "JOINT_NAMES",
    "TOPICS",
    "Simulation",
    "check_replaceable",
    "record",
    "simulate",
    "static_transforms",
    "truth_dict",
    "write_bag",
]

TOPICS = {
    "scan": "/scan",
    "joints": "/joint_states",
    "odom": "/odom",
    "imu": "/imu",
    "image": "/camera/camera/color/image_raw/compressed",
    "camera_info": "/camera/camera/color/camera_info",
    "ground_truth": "/ground_truth",
}
JOINT_NAMES = ["left_wheel_joint", "right_wheel_joint"]


def mount_transform(mount: list) -> np.ndarray:
    """``(4, 4)`` from a mount ``[x, y, z, roll, pitch, yaw]``."""
    return geo.make_transform(geo.rpy_to_matrix(*mount[3:6]), mount[:3])


def static_transforms(world: World) -> list[tuple[str, str, np.ndarray]]:
    """``/tf_static``: base_link → laser, imu_link, camera_link; camera_link → optical frame."""
    out = [
        ("base_link", world.lidar.frame_id, mount_transform(world.lidar.mount)),
        ("base_link", world.robot.gyro.frame_id, mount_transform(world.robot.gyro_mount)),
    ]
    cam = world.camera
    if hasattr(cam, "T_base_link"):
        out.append(("base_link", cam.link_frame_id, cam.T_base_link()))
        out.append((cam.link_frame_id, cam.frame_id, cam.T_link_optical()))
    return out


def write_bag(sim: Simulation, out: str | os.PathLike[str], *, storage: str = "mcap") -> Path:
    """Write ``sim`` as a ROS 2 bag folder ``out`` (atomically); messages in time order."""
    world, robot, lidar = sim.world, sim.world.robot, sim.world.lidar
    deg = np.pi / 180
    events: list[tuple[float, int, str, int]] = []  # (stamp, priority, kind, index)
    for kind, stamps in (
        ("scan", sim.scan_stamps),
        ("joints", sim.joint_stamps),
        ("odom", sim.odom_stamps),
        ("imu", sim.imu_stamps),
        ("gt", sim.gt_stamps),
        ("image", sim.image_stamps if sim.images else np.zeros(0)),
    ):
        events += [(float(s), 1, kind, i) for i, s in enumerate(stamps)]
    events.sort()
    odom_cov = np.diag([2e-3, 2e-3, 1e6, 1e6, 1e6, 5e-3])
    twist_cov = np.diag([1e-3, 1e6, 1e6, 1e6, 1e6, 5e-3])
    gyro_var = (robot.gyro.rate_resolution_deg_s * deg) ** 2 / 12 + (robot.gyro.noise_deg_s * deg) ** 2
    ori_cov = np.diag([1e6, 1e6, (robot.gyro.angle_resolution_deg * deg) ** 2])
    no_acc = np.zeros(9)
    no_acc[0] = -1.0  # REP 145: no accelerometer on the EV3 gyro
    info = world.camera.to_camera_info() if hasattr(world.camera, "to_camera_info") else None
    out = Path(out)
    with BagWriter(out, storage=storage) as w:
        w.tf(sim.t0, static_transforms(world), static=True)
        for stamp, _, kind, i in events:
            if kind == "scan":
                w.scan(
                    TOPICS["scan"], stamp, sim.scans[i], angle_min=lidar.angle_min, angle_increment=lidar.angle_increment,
                    range_min=lidar.range_min, range_max=lidar.range_max, frame_id=lidar.frame_id,
                    time_increment=URG_TIME_INCREMENT, scan_time=lidar.scan_time,
                )  # fmt: skip
            elif kind == "joints":
                w.joint_states(
                    TOPICS["joints"], stamp, JOINT_NAMES, sim.joint_positions[i], sim.joint_velocities[i]
                )
            elif kind == "odom":
                w.odometry(
                    TOPICS["odom"], stamp, sim.odom_poses[i], sim.odom_velocities[i],
                    pose_covariance=odom_cov, twist_covariance=twist_cov,
                )  # fmt: skip
                w.tf(stamp, [("odom", "base_link", geo.transform_from_se2(sim.odom_poses[i]))])
            elif kind == "imu":
                w.imu(
                    TOPICS["imu"], stamp, orientation=geo.quat_from_yaw(sim.gyro_angle[i]),
                    angular_velocity=[0.0, 0.0, sim.gyro_rate[i]], linear_acceleration=[0.0, 0.0, 0.0],
                    frame_id=robot.gyro.frame_id, orientation_covariance=ori_cov,
                    angular_velocity_covariance=np.diag([1e6, 1e6, gyro_var]), linear_acceleration_covariance=no_acc,
                )  # fmt: skip
            elif kind == "gt":
                T = geo.transform_from_se2(sim.gt_poses[i], z=robot.base_height)
                w.pose_stamped(TOPICS["ground_truth"], stamp, T, frame_id="map")
            elif kind == "image":
                w.compressed_image(
                    TOPICS["image"], stamp, sim.images[i], format="jpeg", frame_id=world.camera.frame_id
                )
                if info is not None:
                    info.stamp = stamp
                    w.camera_info(TOPICS["camera_info"], stamp, info)
    return out


def check_replaceable(out: str | os.PathLike[str], signature: tuple[str, ...]) -> None:
    """Refuse to replace an existing, non-empty folder that does not look like an earlier output.

    Outputs are folders written atomically, i.e. an existing ``out`` is
    replaced as a whole; this guards against ``--out .`` or ``--out ~``.
    """
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise LegoSlamError(f"{p}: exists and is not a folder; choose a new output folder")
    if p.is_dir() and any(p.iterdir()) and not any((p / name).exists() for name in signature):
        raise LegoSlamError(
            f"{p}: folder exists and is not an earlier output (no {' or '.join(signature)}); "
            "it would be replaced as a whole, choose a new output folder"
        )


def truth_dict(sim: Simulation, *, command: str = "") -> dict[str, Any]:
    """The ``truth.yaml`` content: true and nominal parameters, seed, command, frames, summary."""
    r = sim.world.robot
    cam = sim.world.camera
    world_path = sim.world.path
    odom_err = odometry_error(sim)
    d: dict[str, Any] = {
        "scenario": sim.scenario.name,
        "description": sim.scenario.description,
        "seed": sim.seed,
        "command": command,
        "world": world_path.name if world_path else sim.world.name,
        "bag_start": sim.t0,
        "duration": round(sim.drive.duration, 3),
        "path_length": round(sim.drive.path_length(), 4),
        "start_pose_map": [round(float(v), 6) for v in sim.scenario.start],
        "T_map_odom": np.round(sim.T_map_odom, 9).tolist(),
        "true": {
            "wheel_radius_left": r.true_wheel_radius_left,
            "wheel_radius_right": r.true_wheel_radius_right,
            "track_width": r.true_track_width,
            "ticks_per_rev": r.ticks_per_rev,
            "slip_std": r.slip_std,
            "gyro_bias_deg_s_start": float(np.degrees(sim.gyro_bias[0])),
            "gyro_bias_deg_s_end": float(np.degrees(sim.gyro_bias[-1])),
            "gyro_scale_error": r.gyro.scale_error,
            "laser_mount": list(sim.world.lidar.mount),
            "imu_mount": list(r.gyro_mount),
        },
        "nominal": {
            "wheel_radius": r.wheel_radius,
            "track_width": r.track_width,
            "ticks_per_rev": r.ticks_per_rev,
        },
        "robot": to_mapping(r),
        "lidar": to_mapping(sim.world.lidar),
        "summary": {
            "odometry_final_position_error_m": round(odom_err[0], 4),
            "odometry_final_yaw_error_deg": round(odom_err[1], 3),
            "gyro_final_yaw_error_deg": round(gyro_error(sim), 3),
            "frames": len(sim.images),
            "scans": len(sim.scan_stamps),
        },
    }
    if hasattr(cam, "to_dict"):
        d["true"]["camera_mount_xyz"] = list(cam.mount_xyz)
        d["true"]["camera_mount_rpy"] = list(cam.mount_rpy)
        d["camera"] = cam.to_dict()
        d["camera_fps"] = sim.scenario.camera_fps
        d["jpeg_quality"] = sim.scenario.jpeg_quality
    return d


def record(
    world: World,
    scenario: str,
    seed: int,
    out: str | os.PathLike[str],
    *,
    camera: bool = True,
    camera_fps: float | None = None,
    storage: str = "mcap",
    command: str = "",
    progress: bool = False,
) -> Simulation:
    """Simulate and write the bag folder ``out`` with ``truth.yaml`` inside it.

    Raises
    ------
    LegoSlamError
        ``out`` exists and is not a bag folder (it would be replaced as a whole).
    """
    check_replaceable(out, ("metadata.yaml",))
    sim = simulate(world, scenario, seed, camera=camera, camera_fps=camera_fps, progress=progress)
    out = Path(out)
    write_bag(sim, out, storage=storage)
    write_text(out / "truth.yaml", yaml.safe_dump(truth_dict(sim, command=command), sort_keys=False))
    return sim
