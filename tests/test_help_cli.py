"""``lego-slam --help`` and every sub-command's help: each option explained, each action described."""

from __future__ import annotations

import argparse

from lego_slam.cli import build_parser


def _parsers(parser: argparse.ArgumentParser, name: str = "lego-slam"):
    """Every (sub-)parser under ``parser`` with its command line, depth first."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_option_has_a_help_text_and_every_command_a_description():
    missing, undescribed = [], []
    for name, parser in _parsers(build_parser()):
        if name != "lego-slam" and not parser.description:
            undescribed.append(name)
        for action in parser._actions:
            if not isinstance(action, argparse._SubParsersAction) and not action.help:
                missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert missing == [] and undescribed == []
    names = [n for n, _ in _parsers(build_parser())]
    assert {"lego-slam odometry", "lego-slam evaluate", "lego-slam ev3 sim-brick"} <= set(names)


def test_the_recording_positional_is_called_source_everywhere():
    shown = {}
    for name, parser in _parsers(build_parser()):
        for action in parser._actions:
            if action.dest == "source" and not action.option_strings:
                shown[name] = action.metavar
    assert set(shown) >= {"lego-slam info", "lego-slam groundtruth", "lego-slam odometry", "lego-slam icp",
                          "lego-slam map", "lego-slam slam"}  # fmt: skip
    assert set(shown.values()) == {"SOURCE"}


def test_the_listing_read_from_the_sources_is_what_the_modules_say():
    from lego_slam.cli import _command_modules, _summaries

    assert _summaries() == {m.COMMAND: m.HELP for m in _command_modules()}


def test_running_one_command_imports_only_its_module(capsys):
    import sys

    from lego_slam.cli import main

    before = {m for m in sys.modules if m.startswith("lego_slam.cli.")}
    assert main(["version"]) == 0
    loaded = {m for m in sys.modules if m.startswith("lego_slam.cli.")} - before
    assert loaded <= {"lego_slam.cli.version", "lego_slam.cli._checks"}
