"""Any student's robot: the bundled ``room_loop`` re-laid the way other robots lay out the same data.

Each layout is written with the kit's own :class:`~lego_slam.io.writer.BagWriter`
from the first ``N_SCANS`` scans of ``room_loop`` (and the odometry, joints, IMU and
ground truth of that time): the EV3's own layout (the reference), a TurtleBot3
(``base_footprint → base_link → base_scan``, ``wheel_left_joint`` /
``wheel_right_joint`` turning as a Burger's would), a laser mounted backwards or
upside down straight under ``base_footprint`` (no ``base_link``), two scan topics
under other names, and a bag with ``/odom`` but no joints.  The trajectory on each
must be as accurate as on the reference (ATE within 25 % + 3 mm of it).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.core import data
from lego_slam.core.errors import RecordingError
from lego_slam.core.geometry import rpy_to_matrix, transform_from_se2
from lego_slam.core.trajectory import read_tum
from lego_slam.evaluation.metrics import ate
from lego_slam.icp.scan import ranges_to_points, to_base
from lego_slam.io import open_recording
from lego_slam.io.frames import base_frame, sensor_mount, upright_scans
from lego_slam.io.robots import load_profile, profile_for_joints
from lego_slam.io.tf import TFBuffer
from lego_slam.io.writer import BagWriter

N_SCANS = 400
EV3 = (0.028, 0.125)  # wheel radius, track width of the bundled bag's robot
BURGER = (0.033, 0.160)


def _T(xyz, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*rpy)
    T[:3, 3] = xyz
    return T


def _burger_wheels(phi: np.ndarray) -> np.ndarray:
    """EV3 wheel angles ``(N, 2)`` → the angles a Burger's wheels turn through for the same motion."""
    (r, b), (r2, b2) = EV3, BURGER
    d = r * phi
    centre, turn = d.mean(axis=1), (d[:, 1] - d[:, 0]) / b
    return np.column_stack([centre - b2 / 2 * turn, centre + b2 / 2 * turn]) / r2


@pytest.fixture(scope="module")
def source():
    """The first N_SCANS scans of room_loop and everything recorded until the last of them."""
    rec = open_recording(data.path("bags/room_loop"))
    s = rec.scan()
    t_end = float(s.stamps[N_SCANS - 1]) + 0.05
    return rec, s, t_end


def _write(path: Path, src, layout: dict) -> Path:
    """Write one re-laid bag: ``layout`` says the frames, names, scan rows and which streams to keep."""
    rec, s, t_end = src
    base, mount = layout.get("base", "base_link"), layout["mount"]
    with BagWriter(path) as w:
        w.tf(float(s.stamps[0]), layout["static"], static=True)
        odom = rec.odom()
        keep = odom.stamps <= t_end
        for t, pose, vel in zip(odom.stamps[keep], odom.poses[keep], odom.velocities[keep], strict=True):
            w.odometry(layout.get("odom_topic", "/odom"), t, pose, vel, child_frame_id=base)
            w.tf(t, [("odom", base, transform_from_se2(pose))])
        if layout.get("joints", True):
            j = rec.joints()
            keep = j.stamps <= t_end
            cols = [j.column("left_wheel_joint"), j.column("right_wheel_joint")]
            phi = j.positions[keep][:, cols]
            phi = _burger_wheels(phi) if layout.get("burger") else phi
            for t, p in zip(j.stamps[keep], phi, strict=True):
                w.joint_states(
                    "/joint_states",
                    t,
                    layout.get("joint_names", ["left_wheel_joint", "right_wheel_joint"]),
                    p,
                )
        imu = rec.imu_stream()
        keep = imu.stamps <= t_end
        for t, wv, a in zip(
            imu.stamps[keep], imu.angular_velocity[keep], imu.linear_acceleration[keep], strict=True
        ):
            w.imu("/imu", t, angular_velocity=wv, linear_acceleration=a)
        gt = rec.ground_truth
        keep = gt.stamps <= t_end
        for t, T in zip(gt.stamps[keep], gt.matrices[keep], strict=True):
            w.pose_stamped("/ground_truth", t, T)
        angles, rows = layout.get("angles", s.angles), layout.get("rows", lambda r: r)
        for topic in layout.get("scan_topics", ["/scan"]):
            for i in range(N_SCANS):
                w.scan(topic, float(s.stamps[i]), rows(s.ranges[i]), angle_min=float(angles[0]),
                       angle_increment=float(angles[1] - angles[0]), range_min=s.range_min, range_max=s.range_max,
                       frame_id=mount, time_increment=s.time_increment, scan_time=s.scan_time)  # fmt: skip
    return path


EV3_MOUNT = _T([0.04, 0.0, 0.20])
LAYOUTS = {
    "ev3": {"mount": "laser", "static": [("base_link", "laser", EV3_MOUNT)]},
    "turtlebot3": {
        "base": "base_footprint",
        "mount": "base_scan",
        "static": [
            ("base_footprint", "base_link", _T([0.0, 0.0, 0.010])),
            ("base_link", "base_scan", _T([0.04, 0.0, 0.19])),
            ("base_link", "imu_link", _T([-0.032, 0.0, 0.068])),
        ],
        "joint_names": ["wheel_left_joint", "wheel_right_joint"],
        "burger": True,
    },
    "backwards": {  # turned half a turn about z: a beam at angle a in the base is at a - pi in the laser
        "base": "base_footprint",
        "mount": "laser",
        "static": [("base_footprint", "laser", _T([0.04, 0.0, 0.20], (0.0, 0.0, np.pi)))],
        "angles_shift": np.pi,
    },
    "upside_down": {  # half a turn about x: angle a in the base is -a in the laser, beams in reverse order
        "base": "base_footprint",
        "mount": "laser",
        "static": [("base_footprint", "laser", _T([0.04, 0.0, 0.20], (np.pi, 0.0, 0.0)))],
        "reversed": True,
    },
    "two_scans": {
        "mount": "laser",
        "static": [("base_link", "laser", EV3_MOUNT)],
        "scan_topics": ["/robot1/scan", "/robot2/scan"],
    },  # fmt: skip
    "odom_only": {"mount": "laser", "static": [("base_link", "laser", EV3_MOUNT)], "joints": False},
}


@pytest.fixture(scope="module")
def bags(source, tmp_path_factory):
    """Every layout of LAYOUTS as a bag folder (written on first use)."""
    root = tmp_path_factory.mktemp("layouts")
    made: dict[str, Path] = {}
    s = source[1]

    def get(name: str) -> Path:
        if name not in made:
            layout = dict(LAYOUTS[name])
            if "angles_shift" in layout:
                layout["angles"] = s.angles + layout["angles_shift"]
            if layout.get("reversed"):  # the laser's first beam now points where the last one did
                layout["angles"] = -s.angles[::-1]
                layout["rows"] = lambda r: np.ascontiguousarray(r[::-1])
            made[name] = _write(root / name, source, layout)
        return made[name]

    return get


def _slam_ate(bag: Path, out: Path, *extra: str) -> float:
    code = main(["slam", str(bag), "--out", str(out), "--no-bag", "-q", *extra])
    assert code == 0
    return _ate(read_tum(out / "trajectory.tum"), open_recording(bag).ground_truth)


def _icp_ate(bag: Path, out: Path, *extra: str) -> float:
    code = main(["icp", str(bag), "--out", str(out), "-q", *extra])
    assert code == 0
    return _ate(read_tum(out), open_recording(bag).ground_truth)


def _ate(est, gt) -> tuple[float, float]:
    """RMS ATE (m) after the best planar alignment, and after aligning the first pose only.

    The second catches a trajectory turned as a whole (a wrong mount's rotation), which
    the best alignment would remove.
    """
    return ate(est, gt, align="se2").rmse, ate(est, gt, align="first").rmse


@pytest.fixture(scope="module")
def reference(bags, tmp_path_factory):
    """ATE of SLAM (wheels + gyro) and of ICP odometry on the EV3's own layout, same cut."""
    out = tmp_path_factory.mktemp("reference")
    return {
        "slam": _slam_ate(bags("ev3"), out / "slam"),
        "icp": _icp_ate(bags("ev3"), out / "icp.tum"),
    }


def _as_good(value: tuple[float, float], ref: tuple[float, float]) -> bool:
    """Both ATEs within 25 % + 3 mm of the reference's."""
    return all(abs(v - r) <= 0.25 * r + 0.003 for v, r in zip(value, ref, strict=True))


# ------------------------------------------------------------------ layouts
@pytest.mark.slow
def test_reference_is_a_real_trajectory(reference):
    assert 0.0 < reference["slam"][0] < 0.15 and 0.0 < reference["icp"][0] < 0.3


@pytest.mark.slow
def test_turtlebot3_layout_runs_slam_with_its_profile(bags, reference, tmp_path):
    got = _slam_ate(bags("turtlebot3"), tmp_path / "slam", "--robot", "turtlebot3_burger")
    assert _as_good(got, reference["slam"]), (got, reference["slam"])


@pytest.mark.slow
def test_turtlebot3_without_profile_falls_back_to_lidar_seeded_by_odom(bags, reference, tmp_path, capsys):
    got = _slam_ate(bags("turtlebot3"), tmp_path / "slam")
    err = capsys.readouterr().err
    assert "turtlebot3_burger" in err and "/odom" in err
    assert got[0] < 0.15 and got[1] < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["backwards", "upside_down"])
def test_a_laser_mounted_another_way_under_base_footprint(bags, reference, tmp_path, name):
    got = _slam_ate(bags(name), tmp_path / "slam")
    assert _as_good(got, reference["slam"]), (name, got, reference["slam"])
    icp = _icp_ate(bags(name), tmp_path / "icp.tum")
    assert _as_good(icp, reference["icp"]), (name, icp, reference["icp"])


@pytest.mark.slow
def test_two_scan_topics_need_a_choice(bags, reference, tmp_path, capsys):
    bag = bags("two_scans")
    assert main(["slam", str(bag), "--out", str(tmp_path / "no"), "--no-bag", "-q"]) == 2
    err = capsys.readouterr().err
    assert "/robot1/scan" in err and "/robot2/scan" in err and "--scan-topic" in err
    assert not (tmp_path / "no").exists()
    got = _slam_ate(bag, tmp_path / "slam", "--scan-topic", "/robot2/scan")
    assert _as_good(got, reference["slam"]), (got, reference["slam"])
    assert main(["icp", str(bag), "--out", str(tmp_path / "x.tum"), "-q", "--topic", "/robot1/scan"]) == 0


@pytest.mark.slow
def test_odom_without_joints_seeds_lidar_odometry(bags, reference, tmp_path):
    bag = bags("odom_only")
    assert not open_recording(bag).joint_states
    got = _icp_ate(bag, tmp_path / "icp.tum")
    assert _as_good(got, reference["icp"]), (got, reference["icp"])


@pytest.mark.slow
def test_unknown_joints_are_named_and_the_odometry_command_stops(bags, tmp_path, capsys):
    code = main(["odometry", str(bags("turtlebot3")), "--out", str(tmp_path / "o.tum")])
    err = capsys.readouterr().err
    assert code == 2 and "turtlebot3_burger" in err and "--robot" in err
    code = main(["odometry", str(bags("turtlebot3")), "--out", str(tmp_path / "o.tum"), "--robot", "turtlebot3_burger"])  # fmt: skip
    assert code == 0 and (tmp_path / "o.tum").is_file()


# ------------------------------------------------------------------ small, fast: frames and profiles
def _tiny(path: Path, static, frame="laser") -> Path:
    angles = np.linspace(-1.5, 1.5, 50)
    with BagWriter(path) as w:
        if static:
            w.tf(1.0, static, static=True)
        for k in range(3):
            w.tf(1.0 + k, [("odom", "base_footprint", transform_from_se2([0.1 * k, 0.0, 0.0]))])
            w.scan("/scan", 1.0 + k, 2.0 + 0.1 * np.cos(angles), angle_min=-1.5, angle_increment=3.0 / 49,
                   range_min=0.05, range_max=5.0, frame_id=frame)  # fmt: skip
    return path


def test_a_missing_mount_stops_naming_the_frames(tmp_path, capsys):
    bag = _tiny(tmp_path / "b", [("base_footprint", "camera", np.eye(4))], frame="lidar_link")
    assert main(["icp", str(bag), "--out", str(tmp_path / "t.tum"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "base_footprint" in err and "lidar_link" in err and "Traceback" not in err
    assert not (tmp_path / "t.tum").exists()


def test_base_frame_option_must_name_a_frame(tmp_path, capsys):
    bag = _tiny(tmp_path / "b", [("base_footprint", "laser", np.eye(4))])
    assert main(["icp", str(bag), "--out", str(tmp_path / "t.tum"), "-q", "--base-frame", "chassis"]) == 2
    assert "chassis" in capsys.readouterr().err
    assert (
        main(["icp", str(bag), "--out", str(tmp_path / "t.tum"), "-q", "--base-frame", "base_footprint"]) == 0
    )


def test_base_frame_is_the_frame_odom_moves_then_the_rep105_names():
    tf = TFBuffer()
    tf.add_dynamic("odom", "chassis", [0.0], np.eye(4)[None])
    tf.add_static("chassis", "base_link", np.eye(4))
    assert base_frame(tf) == "chassis"
    tf2 = TFBuffer()
    tf2.add_static("base_footprint", "laser", np.eye(4))
    assert base_frame(tf2) == "base_footprint"
    assert base_frame(TFBuffer()) is None
    tf3 = TFBuffer()
    tf3.add_static("a", "b", np.eye(4))
    tf3.add_static("c", "d", np.eye(4))
    with pytest.raises(RecordingError, match="--base-frame"):
        base_frame(tf3)


def test_sensor_mount_composes_any_depth_and_orientation():
    tf = TFBuffer()
    A, B, C = _T([0, 0, 0.01]), _T([0.1, 0.0, 0.2], (0.0, 0.0, 0.5)), _T([0.0, 0.05, 0.0], (np.pi, 0.0, 0.0))
    tf.add_static("base_footprint", "base_link", A)
    tf.add_static("base_link", "mast", B)
    tf.add_static("mast", "laser", C)
    assert np.allclose(sensor_mount(tf, "base_footprint", "laser"), A @ B @ C)
    with pytest.raises(RecordingError, match="'base_footprint'.*'nowhere'"):
        sensor_mount(tf, "base_footprint", "nowhere")


@dataclasses.dataclass
class _Scans:
    angles: np.ndarray
    frame_id: str = "laser"


def test_upright_scans_mirror_an_upside_down_laser_into_the_same_points():
    rng = np.random.default_rng(3)
    angles = np.linspace(-2.0, 2.0, 41)
    r = rng.uniform(0.5, 3.0, 41)
    T = _T([0.04, 0.02, 0.2], (np.pi, 0.0, 0.3))
    up, M = upright_scans(_Scans(angles), T)
    assert M[2, 2] > 0
    p3 = (T @ np.vstack([r * np.cos(angles), r * np.sin(angles), np.zeros(41), np.ones(41)]))[:2].T
    assert np.allclose(to_base(ranges_to_points(r, up.angles), M), p3)
    with pytest.raises(ValueError, match="upside down"):
        to_base(ranges_to_points(r, angles), T)
    with pytest.raises(RecordingError, match="tilted"):
        upright_scans(_Scans(angles), _T([0, 0, 0], (0.0, np.pi / 2, 0.0)))
    assert upright_scans(_Scans(angles), _T([0, 0, 0], (0.0, 0.0, 2.0)))[0].angles is angles


def test_robot_profiles_hold_the_published_geometry():
    b, w = load_profile("turtlebot3_burger"), load_profile("turtlebot3_waffle")
    assert (b.robot["wheel_radius"], b.robot["track_width"]) == BURGER
    assert (w.robot["wheel_radius"], w.robot["track_width"]) == (0.033, 0.287)
    assert (
        profile_for_joints(["wheel_right_joint", "wheel_left_joint"], "turtlebot3_waffle").name
        == "turtlebot3_waffle"
    )
    assert profile_for_joints(["left_wheel_joint", "right_wheel_joint", "arm"]).name == "ev3"
    with pytest.raises(RecordingError, match="'caster', 'l', 'r'"):
        profile_for_joints(["caster", "l", "r"])
    with pytest.raises(RecordingError, match="choose one with --robot"):
        profile_for_joints(["wheel_left_joint", "wheel_right_joint"])
    with pytest.raises(RecordingError, match="bundled profiles"):
        load_profile("no_such_robot")
