"""The simulated EV3 brick's physics is the kit's robot model; its sensors are the EV3's."""

from __future__ import annotations

import dataclasses

import numpy as np

from lego_slam.ev3.sim_brick import SimulatedEV3
from lego_slam.sim.params import RobotParams
from lego_slam.sim.robot import driver_odometry, encoder_ticks, simulate_drive

# (time, v, w): drive, arc, spin, stop (times in seconds from the start)
SCRIPT = [(0.0, 0.12, 0.0), (1.5, 0.1, 0.5), (3.0, 0.0, -0.8), (4.2, 0.0, 0.0)]


def _wheel_setpoints(v, w, r):
    k = 180 / np.pi
    return (v - w * r.track_width / 2) / r.wheel_radius * k, (v + w * r.track_width / 2) / r.wheel_radius * k


def _drive_script(hw, robot, t_end, read_rate=50.0):
    """Apply SCRIPT to ``hw`` at its times, reading at ``read_rate``; returns the reads."""
    reads, k = [], 0
    for t in np.arange(0.0, t_end, 1.0 / read_rate):
        while k < len(SCRIPT) and SCRIPT[k][0] <= t:
            hw.drive(*_wheel_setpoints(SCRIPT[k][1], SCRIPT[k][2], robot), t)
            k += 1
        reads.append((t, *hw.read(t)))
    return np.array(reads, dtype=float)


def test_stepping_the_brick_reproduces_simulate_drive_exactly_without_slip():
    robot = dataclasses.replace(RobotParams(), slip_std=0.0)
    hw = SimulatedEV3(robot, np.random.default_rng(3))
    _drive_script(hw, robot, 6.0)
    log = hw.drive_log()

    def controller(t, pose):
        cmd = [c for c in SCRIPT if c[0] <= t + 1e-12][-1]
        return cmd[1], cmd[2], t >= 6.0 - 1e-9

    ref = simulate_drive(robot, controller, np.zeros(3), np.random.default_rng(0), max_duration=7.0)
    n = min(len(ref.t), len(log.t))
    assert n > 2900
    np.testing.assert_allclose(log.t[:n], ref.t[:n], atol=1e-9)
    np.testing.assert_allclose(log.poses[:n], ref.poses[:n], atol=1e-12)
    np.testing.assert_allclose(log.wheel_angles[:n], ref.wheel_angles[:n], atol=1e-12)
    # the motion is the scripted one: 1.5 s at 0.12 m/s (minus the ramp), then an arc, a spin
    assert 0.15 < log.poses[750, 0] < 0.18
    # nominal heading change with the 2 rad/s^2 ramps: 0.6875 (arc) - 0.5375 (spin) - 0.16 (stop)
    # = -0.01 rad, turned by the true geometry (radii -1 %, track +2.5 %): x 0.9656
    assert abs(log.poses[-1, 2] - (-0.01 * 0.9656)) < 0.003


def test_encoders_count_whole_degrees_and_the_gyro_counts_clockwise():
    robot = RobotParams()
    hw = SimulatedEV3(robot, np.random.default_rng(1))
    reads = _drive_script(hw, robot, 5.0)
    log = hw.drive_log()
    t, ticks = reads[:, 0], reads[:, 1:3].astype(int)
    np.testing.assert_array_equal(ticks, encoder_ticks(log, t, robot.ticks_per_rev))
    assert np.all(reads[:, 5] == np.round(reads[:, 5]))  # whole degrees
    yaw = np.interp(t, log.t, log.poses[:, 2])
    # EV3 sign: clockwise positive, i.e. minus the ROS yaw; within quantisation + bias + scale error
    np.testing.assert_allclose(-reads[:, 5], np.degrees(yaw), atol=2.0)
    turning = np.abs(np.gradient(np.degrees(yaw), t)) > 20
    assert turning.sum() > 40 and np.all(np.sign(reads[turning, 6]) == -np.sign(np.gradient(yaw, t)[turning]))
    # dead reckoning of these counts is the simulator's driver odometry; it drifts from the truth
    poses, _ = driver_odometry(t, ticks, robot)
    true_end = log.poses[-1]
    err = np.linalg.norm(poses[-1, :2] - true_end[:2])
    assert 1e-4 < err < 0.03


def test_stop_brakes_faster_than_the_ramp():
    robot = RobotParams()
    hw = SimulatedEV3(robot, np.random.default_rng(2))
    hw.drive(*_wheel_setpoints(0.15, 0.0, robot), 0.0)
    hw.read(1.0)
    assert np.allclose(hw.wheel_speeds(), 0.15 / robot.wheel_radius)
    hw.stop()
    hw.read(1.1)  # braking at 4x the 0.4 m/s^2 ramp: 0.15 m/s gone within 0.094 s
    np.testing.assert_array_equal(hw.wheel_speeds(), [0.0, 0.0])
