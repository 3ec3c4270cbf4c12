"""Conventions every part of the kit keeps: ``-q`` and ``--version`` on every command, ROS never reads sys.argv."""

from __future__ import annotations

import argparse
import ast

import pytest
from package_graph import PACKAGE

from lego_slam import __version__
from lego_slam.cli import build_parser, main


def _leaves(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
        return
    for name, child in subs[0].choices.items():
        yield from _leaves(child, (*prefix, name))


LEAVES = {" ".join(name): p for name, p in _leaves(build_parser())}


def test_every_command_is_found():
    assert {"info", "markers", "slam", "ros play", "ev3 record", "version"} <= set(LEAVES)


@pytest.mark.parametrize("command", sorted(LEAVES))
def test_every_command_takes_quiet_and_version(command):
    options = LEAVES[command]._option_string_actions
    assert {"-q", "--quiet", "--version"} <= set(options), command
    assert options["-q"] is options["--quiet"] and options["--quiet"].dest == "quiet"


@pytest.mark.parametrize("command", ["info", "markers", "ros play", "ev3 drive", "version"])
def test_command_version_prints_the_kits_version(command, capsys):
    assert main([*command.split(), "--version"]) == 0
    printed = capsys.readouterr().out
    assert printed == f"lego-slam {__version__}\n"
    assert main(["version"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == printed.strip()  # what `lego-slam version` starts with


def test_quiet_silences_the_summary_line(tmp_path, capsys):
    from lego_slam.core import data

    bag = str(data.path("bags/room_spin"))
    assert main(["groundtruth", bag, "--out", str(tmp_path / "a.tum")]) == 0
    assert "wrote" in capsys.readouterr().out
    assert main(["groundtruth", bag, "--out", str(tmp_path / "b.tum"), "-q"]) == 0
    assert capsys.readouterr().out == ""
    assert (tmp_path / "b.tum").read_text() == (tmp_path / "a.tum").read_text()


def _rclpy_init_calls():
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "init"
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == "rclpy"
            ):
                yield f"{path.relative_to(PACKAGE.parent)}:{node.lineno}", node


def test_rclpy_init_never_parses_the_processes_argv():
    """``rclpy.init()`` without ``args`` reads ``sys.argv`` (a test runner's, the CLI's options): never."""
    calls = list(_rclpy_init_calls())
    assert len(calls) >= 3  # the node runner, the live-test harness, the EV3 driver
    missing = [where for where, node in calls if not any(k.arg == "args" for k in node.keywords)]
    bare = [
        where
        for where, node in calls
        for k in node.keywords
        if k.arg == "args" and isinstance(k.value, ast.Constant) and k.value.value is None
    ]
    assert missing == [] and bare == []
