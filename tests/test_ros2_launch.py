"""The launch files' command lines, evaluated without ROS: every ``lego-slam`` command parses, arguments land.

``launch`` (ROS 2's launch system) is not in the PyPI wheels, so a minimal
stand-in records the actions and this file resolves them for given launch
arguments the way ``ros2 launch`` does (substitutions joined, conditions
``true``/``false``, ``PythonExpression`` evaluated, ``OpaqueFunction`` called).
"""

from __future__ import annotations

import importlib
import sys
import types

import pytest

from lego_slam.cli import build_parser


class _Config:  # LaunchConfiguration
    def __init__(self, name):
        self.name = name


class _Expr:  # PythonExpression
    def __init__(self, parts):
        self.parts = parts


class _Cond:
    def __init__(self, what, negate=False):
        self.what, self.negate = what, negate


class _Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def fake_launch(monkeypatch):
    mods = {
        "launch": types.ModuleType("launch"),
        "launch.actions": types.ModuleType("launch.actions"),
        "launch.conditions": types.ModuleType("launch.conditions"),
        "launch.substitutions": types.ModuleType("launch.substitutions"),
    }
    mods["launch"].LaunchDescription = lambda actions: list(actions)
    for name in ("DeclareLaunchArgument", "ExecuteProcess", "OpaqueFunction"):
        setattr(mods["launch.actions"], name, type(name, (_Action,), {}))
    mods["launch.conditions"].IfCondition = lambda w: _Cond(w)
    mods["launch.conditions"].UnlessCondition = lambda w: _Cond(w, negate=True)
    mods["launch.substitutions"].LaunchConfiguration = _Config
    mods["launch.substitutions"].PythonExpression = _Expr
    for k, m in mods.items():
        monkeypatch.setitem(sys.modules, k, m)


def _text(sub, args) -> str:
    if isinstance(sub, str):
        return sub
    if isinstance(sub, _Config):
        return args[sub.name]
    if isinstance(sub, _Expr):
        return str(eval("".join(_text(p, args) for p in sub.parts)))  # noqa: S307 - the file's own expression
    return "".join(_text(p, args) for p in sub)


def _commands(module: str, **given) -> list[list[str]]:
    """The command lines ``ros2 launch <module> k:=v ...`` would start, in order."""
    actions = importlib.import_module(f"lego_slam.ros2.launch.{module}").generate_launch_description()
    args = {
        a.args[0]: a.kwargs["default_value"] for a in actions if type(a).__name__ == "DeclareLaunchArgument"
    }
    assert set(given) <= set(args), f"unknown launch arguments {set(given) - set(args)}"
    args |= given

    class Context:
        def perform_substitution(self, sub):
            return _text(sub, args)

    out, todo = [], list(actions)
    while todo:
        a = todo.pop(0)
        cond = a.kwargs.get("condition")
        if cond is not None and (_text(cond.what, args).lower() == "true") == cond.negate:
            continue
        kind = type(a).__name__
        if kind == "OpaqueFunction":
            todo[:0] = a.kwargs["function"](Context())
        elif kind == "ExecuteProcess":
            prefix = a.kwargs.get("prefix")
            out.append((prefix.split() if prefix else []) + [_text(c, args) for c in a.kwargs["cmd"]])
    return out


def _parses(cmd: list[str]):
    """``lego-slam ...`` command lines must parse with the kit's own CLI parser."""
    assert cmd[0] == "lego-slam"
    return build_parser().parse_args(cmd[1:])


def test_driver_launch_on_the_robot(fake_launch):
    cmds = _commands("lego_driver_launch", host="192.168.1.42", max_speed="0.2")
    assert len(cmds) == 1
    a = _parses(cmds[0])
    assert (a.command, a.ev3_command, a.host, a.port) == ("ev3", "drive", "192.168.1.42", 8757)
    assert a.param == ["max_speed:=0.2", "max_turn_rate:=2.0"]


def test_driver_launch_rehearsal_with_lidar_teleop_and_recording(fake_launch):
    cmds = _commands("lego_driver_launch", sim="true", lidar="true", teleop="true", record="my_room",
                     laser_mount="0.05 -0.01 0.21")  # fmt: skip
    brick, drive = _parses(cmds[0]), _parses(cmds[1])
    assert (brick.ev3_command, brick.port) == ("sim-brick", 8757)
    assert (drive.ev3_command, drive.host, drive.port) == ("drive", "127.0.0.1", 8757)
    assert cmds[2] == ["ros2", "launch", "urg_node2", "urg_node2.launch.py"]
    laser, imu = cmds[3], cmds[4]
    assert laser[:4] == ["ros2", "run", "tf2_ros", "static_transform_publisher"]
    assert laser[4:] == ["--x", "0.05", "--y", "-0.01", "--z", "0.21", "--frame-id", "base_link",
                         "--child-frame-id", "laser"]  # fmt: skip
    assert imu[-1] == "imu_link" and imu[imu.index("--x") + 1] == "-0.02"
    assert cmds[5][:3] == ["xterm", "-e", "ros2"] and "teleop_twist_keyboard" in cmds[5]
    record = cmds[6]
    assert record[:6] == ["ros2", "bag", "record", "-s", "mcap", "-o"] and record[6] == "my_room"
    assert {"/scan", "/odom", "/joint_states", "/imu", "/tf", "/tf_static"} <= set(record[7:])
    assert len(cmds) == 7  # no rviz unless asked


def test_live_slam_launch_plays_a_bag_into_the_nodes(fake_launch):
    cmds = _commands("live_slam_launch", bag="data/bags/room_loop", rate="2.0")
    parsed = [_parses(c) for c in cmds]
    assert [(p.command, p.ros_node) for p in parsed] == [("ros", "icp"), ("ros", "map"), ("ros", "play")]
    assert parsed[1].param == ["pose_topic:=/odom_icp"]
    assert (parsed[2].bag, parsed[2].rate) == ("data/bags/room_loop", 2.0)
    assert len(_commands("live_slam_launch", icp="false", map="false")) == 0  # no bag: nothing is played
