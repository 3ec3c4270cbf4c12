"""The simulated EV3: kinematics, encoders, driver odometry drift, gyro, teleop scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.core import data
from lego_slam.core import geometry as geo
from lego_slam.sim.geometry2d import point_segment_distance
from lego_slam.sim.params import GyroParams, RobotParams
from lego_slam.sim.robot import (
    driver_odometry,
    encoder_ticks,
    sensor_stamps,
    simulate_drive,
    simulate_gyro,
)
from lego_slam.sim.scenarios import make_scenario
from lego_slam.sim.teleop import TeleopConfig, TeleopDriver
from lego_slam.sim.world import load_world

PERFECT = RobotParams(left_radius_error=0.0, right_radius_error=0.0, track_error=0.0, slip_std=0.0)


def constant(v, w, duration):
    def ctl(t, pose):
        return (v, w, False) if t < duration else (0.0, 0.0, True)

    return ctl


def test_perfect_robot_follows_the_command():
    log = simulate_drive(PERFECT, constant(0.1, 0.0, 5.0), np.zeros(3), np.random.default_rng(0))
    # ramps up and down at 0.4 m/s^2: distance = v * T exactly (symmetric ramps)
    assert log.poses[-1, 0] == pytest.approx(0.5, abs=2e-3)
    assert abs(log.poses[-1, 1]) < 1e-9 and abs(log.poses[-1, 2]) < 1e-9
    log = simulate_drive(PERFECT, constant(0.0, 0.5, 2 * np.pi), np.zeros(3), np.random.default_rng(0))
    assert log.poses[-1, 2] == pytest.approx(np.pi, abs=5e-3)
    assert np.linalg.norm(log.poses[-1, :2]) < 1e-9  # turning on the spot


def test_true_geometry_errors_bend_the_path():
    # the right wheel smaller than the left: a straight command curves to the right
    r = RobotParams(left_radius_error=0.0, right_radius_error=-0.01, track_error=0.0, slip_std=0.0)
    log = simulate_drive(r, constant(0.1, 0.0, 10.0), np.zeros(3), np.random.default_rng(0))
    expected = -0.01 * r.wheel_radius / 2 * (log.wheel_angles[-1].mean()) / r.track_width * 2
    assert log.poses[-1, 2] == pytest.approx(expected, rel=0.02)
    # a wider true track turns less than commanded
    r = RobotParams(left_radius_error=0.0, right_radius_error=0.0, track_error=0.03, slip_std=0.0)
    log = simulate_drive(r, constant(0.0, 0.5, 2 * np.pi), np.zeros(3), np.random.default_rng(0))
    assert log.poses[-1, 2] == pytest.approx(np.pi / 1.03, abs=5e-3)


def test_encoders_count_whole_degrees():
    log = simulate_drive(PERFECT, constant(0.1, 0.0, 2.0), np.zeros(3), np.random.default_rng(0))
    t = np.linspace(0, log.duration, 50)
    ticks = encoder_ticks(log, t, 360)
    assert ticks.dtype.kind == "i" and np.all(np.diff(ticks, axis=0) >= 0)
    exact = np.degrees(np.column_stack([np.interp(t, log.t, log.wheel_angles[:, k]) for k in range(2)]))
    assert np.all((exact - ticks >= -1e-6) & (exact - ticks < 1.0))


def test_driver_odometry_known_answers():
    r = RobotParams(wheel_radius=0.03, track_width=0.12, ticks_per_rev=360)
    stamps = np.arange(5.0)
    # left -90 deg, right +90 deg per step: turning on the spot by 2 * (pi/2 * 0.03) / 0.12 rad per step
    ticks = np.column_stack([-90 * np.arange(5), 90 * np.arange(5)])
    poses, vel = driver_odometry(stamps, ticks, r)
    step = 2 * (np.pi / 2 * 0.03) / 0.12
    np.testing.assert_allclose(np.unwrap(poses[:, 2]), step * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(poses[:, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(vel[1:, 2], step, atol=1e-12)


def _loop(seed=0):
    world = load_world(data.path("worlds/room.yaml"))
    rng = np.random.default_rng(seed)
    sc = make_scenario(world, "loop", rng)
    log = simulate_drive(
        world.robot, TeleopDriver(sc.plan, TeleopConfig.from_robot(world.robot)), sc.start, rng
    )
    return world, sc, log


@pytest.fixture(scope="module")
def loop():
    return _loop()


@pytest.mark.slow
def test_loop_scenario_is_a_realistic_teleop_drive(loop):
    world, sc, log = loop
    assert 90 <= log.duration <= 180  # 1.5-3 min
    assert log.path_length() > 10.0
    # back at the start, facing the same way, never closer than 10 cm to a wall or obstacle
    assert np.linalg.norm(log.poses[-1, :2] - sc.start[:2]) < 0.15
    assert abs(geo.wrap_angle(log.poses[-1, 2] - sc.start[2])) < np.radians(5)
    assert point_segment_distance(log.poses[::20, :2], world.segments()).min() > 0.1
    # stops and turns on the spot happen
    v, w = log.commands[:, 0], log.commands[:, 1]
    assert np.mean((v == 0) & (w == 0)) > 0.1 and np.mean((v == 0) & (w != 0)) > 0.05


def test_driver_odometry_drifts_a_few_percent_and_the_gyro_much_less(loop):
    world, sc, log = loop
    rng = np.random.default_rng(1)
    stamps = sensor_stamps(0.0, log.duration, 30.0, 0.0015, rng)
    odom, _ = driver_odometry(stamps, encoder_ticks(log, stamps, 360), world.robot)
    truth = geo.compose(geo.inverse(sc.start), log.pose_at(stamps))
    drift = np.linalg.norm(odom[-1, :2] - truth[-1, :2]) / log.path_length()
    assert 0.01 < drift < 0.08
    odom_heading = np.abs(np.unwrap(odom[:, 2]) - np.unwrap(truth[:, 2])).max()
    g = simulate_gyro(log, stamps, world.robot.gyro, np.random.default_rng(2))
    gyro_heading = np.abs(g.angle - (np.interp(stamps, log.t, log.poses[:, 2]) - sc.start[2])).max()
    assert np.radians(5) < odom_heading and gyro_heading < odom_heading / 3


def test_gyro_quantisation_bias_and_scale():
    t = np.linspace(0.0, 60.0, 60001)
    still = type("L", (), {})()
    still.t, still.poses = t, np.zeros((len(t), 3))
    gp = GyroParams(bias_deg_s=0.2, bias_walk_deg_s_sqrt_s=0.0, noise_deg_s=0.0)
    g = simulate_gyro(still, np.arange(0.0, 60.0, 0.02), gp, np.random.default_rng(0))
    assert np.all(g.rate == 0.0)  # 0.2 deg/s rounds to 0 deg/s ...
    assert np.degrees(g.angle[-1]) == pytest.approx(12.0, abs=1.0)  # ... but the angle drifts 0.2 deg/s
    assert np.allclose(np.degrees(g.angle) % 1.0 * (1 - np.degrees(g.angle) % 1.0), 0, atol=1e-9)
    turning = type("L", (), {})()
    turning.t, turning.poses = t, np.column_stack([0 * t, 0 * t, 0.5 * t])
    gp = GyroParams(bias_deg_s=0.0, bias_walk_deg_s_sqrt_s=0.0, noise_deg_s=0.0, scale_error=-0.01)
    g = simulate_gyro(turning, np.arange(0.0, 60.0, 0.02), gp, np.random.default_rng(0))
    assert g.angle[-1] == pytest.approx(0.99 * 0.5 * (60 - 0.02), abs=np.radians(1))
    assert np.allclose(np.degrees(g.rate[1:]), np.round(np.degrees(0.99 * 0.5)))


def test_sensor_stamps_rate_and_jitter():
    rng = np.random.default_rng(0)
    s = sensor_stamps(100.0, 110.0, 10.0, 0.002, rng)
    assert np.all(np.diff(s) > 0) and len(s) in (99, 100)
    d = np.diff(s)
    assert d.mean() == pytest.approx(0.1, abs=1e-3) and 0.001 < d.std() < 0.005


def test_spin_scenario_turns_a_bit_more_than_once():
    world = load_world(data.path("worlds/room.yaml"))
    rng = np.random.default_rng(0)
    sc = make_scenario(world, "spin", rng)
    log = simulate_drive(
        world.robot, TeleopDriver(sc.plan, TeleopConfig.from_robot(world.robot)), sc.start, rng
    )
    turned = np.degrees(log.poses[-1, 2] - log.poses[0, 2])
    assert 360 < turned < 400
    assert np.linalg.norm(log.poses[:, :2] - sc.start[:2], axis=1).max() < 0.02  # on the spot
