"""Hostile inputs for every ``lego-slam`` sub-command, generated from the parser (issue 17).

The matrix is built by walking :func:`lego_slam.cli.build_parser`: every leaf
command, its positionals and options.  ``ROLES`` says which of them are paths
and what they hold (the only hand-written table; a test fails when a new
string option has no role).  Every case asserts the same contract:

* exit 0 only with a correct output (the files exist and parse; damage that
  was read through is reported as a ``warning:`` naming the input);
* otherwise exit 2 with exactly one ``error:`` line on stderr naming the file
  or option and the problem (warnings may precede it);
* never a traceback, never a changed input (checksums of every input file
  and folder listing before and after), never a partial output (nothing new
  where the outputs go, an earlier output unchanged).

Classes: bad inputs (missing, empty file, empty folder, cut mcap/db3/ROS 1
bag/CARMEN/TUM/YAML, binary garbage, wrong format, damaged-but-readable),
outputs on or inside inputs (same path, inside the bag, via a symlink, via
``..``, a folder around the input), unwritable outputs (under a regular file,
under /proc, /dev/full, a user's folder that is no earlier output), an old
output after a failed run, odd paths (spaces, unicode, leading dash after
``--``), out-of-range values of every numeric option, and in subprocesses a
full disk (RLIMIT_FSIZE), a closed stdout (``| head``) and Ctrl-C.
"""

from __future__ import annotations

import argparse
import bz2
import hashlib
import math
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

from lego_slam.cli import build_parser, main
from lego_slam.core import data

REC, TRAJ, REF, RELATIONS, ROBOT, WORLD, IMAGES = (
    "rec",
    "traj",
    "ref",
    "relations",
    "robot",
    "world",
    "images",
)
OUT_FILE, OUT_FOLDER = "out-file", "out-folder"
INPUT_ROLES = (REC, TRAJ, REF, RELATIONS, ROBOT, WORLD, IMAGES)

#: what each path argument of each command holds (dest → role); the rest of the matrix comes from the parser
ROLES: dict[str, dict[str, str]] = {
    "info": {"source": REC},
    "icp": {"source": REC, "out": OUT_FILE, "save_config": OUT_FILE},
    "map": {"source": REC, "out": OUT_FILE, "poses": TRAJ, "world": WORLD, "bag": OUT_FOLDER},
    "slam": {"source": REC, "out": OUT_FOLDER, "robot": ROBOT},
    "odometry": {"source": REC, "out": OUT_FILE, "robot": ROBOT, "save_robot": OUT_FILE},
    "groundtruth": {"source": REC, "out": OUT_FILE},
    "evaluate": {"estimates": TRAJ, "gt": REF, "relations": RELATIONS, "plot": OUT_FILE},
    "markers": {"source": REC, "out": OUT_FOLDER, "world": WORLD},
    "calibrate": {"images": IMAGES, "out": OUT_FILE, "coverage": OUT_FILE},
    "figures": {"out": OUT_FOLDER},
    "simulate": {"world": WORLD, "out": OUT_FOLDER},
    "version": {},
    "ros play": {"bag": REC},
    "ros icp": {},
    "ros map": {},
    "ros aruco": {},
}
#: string options that are not paths
NOT_PATHS = {"topic", "dictionary", "board", "camera_name", "flags", "scenario", "joints", "imu", "left"}
NOT_PATHS |= {"right", "param", "only"}
NOT_PATHS |= {"odom_topic", "joints_topic", "image_topic", "camera_info_topic", "base_frame"}
#: extra arguments that make the baseline run small and fast
EXTRA = {
    "icp": ["--max-iterations", "10"],
    "calibrate": ["--board", "chessboard:9x6:0.025"],
    "simulate": ["--scenario", "short", "--no-camera"],
    "markers": ["--step", "30", "--no-bag"],
    "slam": ["--no-bag"],
    "evaluate": ["--align", "se2"],
    "figures": ["--only", "fig05_aruco_detection"],
    "ros play": ["--rate", "0"],
    "ros icp": ["--list"],
    "ros map": ["--list"],
    "ros aruco": ["--list"],
}
#: optional inputs the baseline always gives (evaluate needs a reference)
BASE_OPTIONAL = {"evaluate": ("gt",)}
#: files an output gets (suffix of an output file; folders are checked for content)
OUT_SUFFIX = {"save_config": ".json", "save_robot": ".yaml", "plot": ".png", "coverage": ".png"}
SKIPPED = {"ev3": "cli/ev3.py belongs to the ev3 helper of issue 17 (its own hostile tests)"}
#: commands that report through the ROS logger (straight to the file descriptor), not stdout
LOGGER_ONLY = {"ros play"}
#: commands that add files to an existing folder instead of replacing it (the user's files stay)
ADDS_TO_FOLDER = {"figures"}
#: cases that take seconds each (a whole command run, rclpy, matplotlib figures)
SLOW_COMMANDS = {"markers", "figures", "ros play", "simulate", "slam"}


# ------------------------------------------------------------------ the parser
def _leaves(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield " ".join(prefix), parser
        return
    for name, child in subs[0].choices.items():
        yield from _leaves(child, (*prefix, name))


COMMANDS = {name: p for name, p in _leaves(build_parser()) if name.split()[0] not in SKIPPED}


def _actions(cmd: str):
    return [
        a for a in COMMANDS[cmd]._actions if not isinstance(a, argparse._HelpAction) and a.dest != "debug"
    ]


def _numeric(cmd: str):
    """The options of ``cmd`` that take numbers: (flag, nargs, is_int)."""
    out = []
    for a in _actions(cmd):
        if not a.option_strings or a.type is None or a.choices is not None:
            continue
        if a.type is int or getattr(a.type, "__name__", "") == "whole number":
            out.append((a.option_strings[-1], a.nargs, True))
        elif a.type is float or getattr(a.type, "__name__", "") == "number":
            out.append((a.option_strings[-1], a.nargs, False))
    return out


def _flag(cmd: str, dest: str) -> str | None:
    """The option string of ``dest`` (None for a positional)."""
    a = next(a for a in _actions(cmd) if a.dest == dest)
    return a.option_strings[-1] if a.option_strings else None


def _has_quiet(cmd: str) -> bool:
    return any("--quiet" in a.option_strings for a in _actions(cmd))


# ------------------------------------------------------------------ tiny inputs
def _room_ranges(x, y, yaw, angles, half=2.0):
    a = yaw + angles
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 0, (half - x) / c, np.where(c < 0, (-half - x) / c, np.inf))
        ty = np.where(s > 0, (half - y) / s, np.where(s < 0, (-half - y) / s, np.inf))
    return np.minimum(tx, ty)


def _poses(n=30):
    i = np.arange(n)
    yaw = 0.05 * i
    return 100.0 + 0.1 * i, np.sin(yaw), 0.3 + 1 - np.cos(yaw), yaw


def _tiny_bag(path: Path, storage="mcap", backwards=False) -> Path:
    from lego_slam.io.writer import BagWriter

    angles = np.linspace(-np.pi, np.pi, 120, endpoint=False)
    t, x, y, yaw = _poses()
    header = t.copy()
    if backwards:  # header stamps of two scans swapped; the bag's log times stay in order
        header[10], header[11] = header[11], header[10]
    with BagWriter(path, storage=storage) as w:
        w.tf(100.0, [("base_link", "laser", np.eye(4))], static=True)
        for k in range(len(t)):
            msg = w.msg.laser_scan(header[k], _room_ranges(x[k], y[k], yaw[k], angles), angle_min=-np.pi,
                                   angle_increment=2 * np.pi / 120, range_min=0.05, range_max=6.0, frame_id="laser")  # fmt: skip
            w.raw("/scan", "sensor_msgs/msg/LaserScan", header[k], msg, log_time=t[k])
            w.odometry("/odom", t[k], [x[k], y[k], yaw[k]], [0.5, 0, 0.5])
            d = 0.0625 * yaw[k] / 0.028
            w.joint_states("/joint_states", t[k], ["left_wheel_joint", "right_wheel_joint"],
                           [0.05 * k / 0.028 * 10 - d, 0.05 * k / 0.028 * 10 + d])  # fmt: skip
            w.imu("/imu", t[k], angular_velocity=[0, 0, 0.5], linear_acceleration=[0, 0, 9.81])
            pose = np.eye(4)
            pose[:2, 3] = x[k], y[k]
            pose[:2, :2] = [[np.cos(yaw[k]), -np.sin(yaw[k])], [np.sin(yaw[k]), np.cos(yaw[k])]]
            w.pose_stamped("/ground_truth", t[k], pose)
    return path


def _tum_text(dx=0.0) -> str:
    t, x, y, yaw = _poses()
    rows = [f"{t[k]:.6f} {x[k] + dx * k:.6f} {y[k]:.6f} 0 0 0 {math.sin(yaw[k] / 2):.9f} {math.cos(yaw[k] / 2):.9f}"
            for k in range(len(t))]  # fmt: skip
    return "\n".join(rows) + "\n"


def _carmen_text() -> str:
    t, x, y, yaw = _poses()
    angles = np.radians(np.arange(-90, 90))
    lines = ["# CARMEN log written by tests/test_hostile_inputs.py"]
    for k in range(len(t)):
        r = " ".join(f"{v:.3f}" for v in _room_ranges(x[k], y[k], yaw[k], angles))
        lines.append(f"ODOM {x[k]:.4f} {y[k]:.4f} {yaw[k]:.4f} 0.5 0.5 0 {t[k]:.6f} host {t[k]:.6f}")
        lines.append(f"FLASER 180 {r} {x[k]:.4f} {y[k]:.4f} {yaw[k]:.4f} {x[k]:.4f} {y[k]:.4f} {yaw[k]:.4f} "
                     f"{t[k]:.6f} host {t[k]:.6f}")  # fmt: skip
    return "\n".join(lines) + "\n"


def _cut(src: Path, dst: Path, fraction: float) -> Path:
    raw = src.read_bytes()
    dst.write_bytes(raw[: int(len(raw) * fraction)])
    return dst


PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(64))


@pytest.fixture(scope="session")
def kit(tmp_path_factory):
    """Good inputs of every role, made once: ``kit[role]`` is a path, plus damaged variants."""
    from lego_slam.odometry import DiffDriveParams

    d = tmp_path_factory.mktemp("kit")
    k = {REC: _tiny_bag(d / "bag"), "db3bag": _tiny_bag(d / "bagdb3", storage="sqlite3")}
    k["backwards"] = _tiny_bag(d / "backwards", backwards=True)
    (d / "gt.tum").write_text(_tum_text())
    (d / "est.tum").write_text(_tum_text(dx=0.002))
    k[TRAJ], k[REF], k["gt"] = d / "est.tum", d / "gt.tum", d / "gt.tum"
    t = _poses()[0]
    (d / "rel.relations").write_text(
        "".join(f"{t[i]:.6f} {t[i + 5]:.6f} 0.1 0 0 0 0 0.05\n" for i in range(20))
    )
    k[RELATIONS] = d / "rel.relations"
    DiffDriveParams().to_yaml(d / "robot.yaml")
    k[ROBOT] = d / "robot.yaml"
    k[WORLD] = Path(shutil.copy(data.path("worlds/room.yaml"), d / "room.yaml"))
    k[IMAGES] = Path(shutil.copytree(data.path("calibration/chessboard"), d / "chessboard"))
    k["markers"] = data.path("bags/room_spin")
    (d / "tiny.clf").write_text(_carmen_text())
    k["carmen"] = d / "tiny.clf"
    ros1 = data.shared_root() / "rosbag1/laser_scan_matcher_demo.bag"
    k["ros1"] = ros1 if ros1.exists() else None
    return k


# ------------------------------------------------------------------ one case
def _tree(root: Path) -> dict[str, str]:
    """Checksum of every file (and a marker for every folder and symlink) under ``root``."""
    out = {}
    if not os.path.lexists(root):
        return out
    if root.is_file() and not root.is_symlink():
        return {".": hashlib.sha256(root.read_bytes()).hexdigest()}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_file():
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
            else:
                out[rel] = "dir"
    return out


@dataclass
class Case:
    """One hostile run: the command, its arguments (built in a tmp folder) and what is expected."""

    cmd: str
    klass: str
    dest: str | None = None
    value: str | None = None
    names: list[str] = field(default_factory=list)  # what the error line must name (any one)
    may_succeed: bool = False  # exit 0 is right (with correct output)
    must_warn: bool = False  # ... and only with a warning naming the input


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    """Run the CLI in-process; an exception that escapes main() counts as a traceback."""
    import traceback

    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 2
    except BaseException:  # noqa: BLE001 - what the old code let through is what this suite measures
        out, err = capsys.readouterr()
        return -1, out, err + "\nTraceback (escaped main)\n" + traceback.format_exc()
    out, err = capsys.readouterr()
    return rc, out, err


def assert_outcome(rc: int, out: str, err: str, case: Case, outputs: list[Path]) -> None:
    """The contract of the module docstring for one finished run."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if " error: " in line or ": error:" in line]
    warnings = [line for line in lines if ": warning: " in line]
    if rc == 0:
        assert case.may_succeed, f"exit 0 on {case.klass}; stderr: {err!r}"
        if case.must_warn:
            assert warnings and any(n in " ".join(warnings) for n in case.names), (
                f"damage not reported: {err!r}"
            )
        for o in outputs:
            assert o.exists(), f"exit 0 but {o} missing"
            if o.is_dir():
                assert any(o.iterdir()), f"exit 0 but {o} is empty"
            else:
                assert o.stat().st_size > 0, f"exit 0 but {o} is empty"
                if o.suffix == ".tum":
                    from lego_slam.core.trajectory import read_tum

                    assert len(read_tum(o)) > 0
                elif o.suffix in (".yaml", ".json"):
                    assert yaml.safe_load(o.read_text()) is not None
        if not outputs and case.cmd not in LOGGER_ONLY:
            assert out.strip(), "exit 0 without any output"
        return
    assert rc == 2, f"exit {rc} (not 0 or 2) on {case.klass}: {err!r}"
    assert len(errors) == 1 and len(lines) == len(errors) + len(warnings), f"not one error line: {err!r}"
    if case.names:
        assert any(n in errors[0] for n in case.names), f"error does not name {case.names}: {errors[0]!r}"
    for o in outputs:
        assert not os.path.lexists(o) or o.is_symlink(), f"partial output {o} left after exit {rc}"


def _baseline(cmd: str, ins: dict[str, Path], outs: dict[str, Path]) -> list[str]:
    """argv of a good run of ``cmd`` with the inputs ``ins`` and outputs ``outs`` (dest → path)."""
    positional, options = [], []
    for dest, path in {**ins, **outs}.items():
        flag = _flag(cmd, dest)
        if flag is None:
            positional.append(str(path))
        else:
            options += [flag, str(path)]
    argv = [*cmd.split(), *options, *EXTRA.get(cmd, [])]
    if _has_quiet(cmd):
        argv.append("--quiet")
    return [*argv, "--", *positional] if positional else argv


def _base_dests(cmd: str) -> tuple[list[str], list[str]]:
    """(input dests, output dests) a baseline gives: positionals, required options, BASE_OPTIONAL."""
    ins, outs = [], []
    for a in _actions(cmd):
        role = ROLES[cmd].get(a.dest)
        if role is None or not (not a.option_strings or a.required or a.dest in BASE_OPTIONAL.get(cmd, ())):
            continue
        (ins if role in INPUT_ROLES else outs).append(a.dest)
    return ins, outs


def _good_input(kit, cmd: str, dest: str, where: Path) -> Path:
    role = ROLES[cmd][dest]
    src = kit["markers"] if (cmd == "markers" and role == REC) else kit[role]
    dst = where / src.name
    return Path(shutil.copytree(src, dst) if src.is_dir() else shutil.copy(src, dst))


def _out_path(cmd: str, dest: str, where: Path) -> Path:
    role = ROLES[cmd][dest]
    if role == OUT_FOLDER:
        return where / f"{dest}-dir"
    default = ".yaml" if cmd in ("map", "calibrate") else ".tum"
    return where / f"{dest}{OUT_SUFFIX.get(dest, default)}"


def _setup(kit, cmd: str, tmp: Path, extra_in: tuple[str, ...] = ()):
    """Good inputs under tmp/in, outputs planned under tmp/out: (ins, outs) dest → path."""
    (tmp / "in").mkdir()
    (tmp / "out").mkdir()
    in_dests, out_dests = _base_dests(cmd)
    ins = {d: _good_input(kit, cmd, d, tmp / "in") for d in [*in_dests, *extra_in]}
    outs = {d: _out_path(cmd, d, tmp / "out") for d in out_dests}
    return ins, outs


def _execute(case: Case, argv: list[str], tmp: Path, outputs: list[Path], capsys):
    before = _tree(tmp / "in"), _tree(tmp / "user")
    listing = sorted(p.name for p in (tmp / "out").iterdir())
    rc, out, err = run(argv, capsys)
    assert_outcome(rc, out, err, case, outputs)
    assert (_tree(tmp / "in"), _tree(tmp / "user")) == before, "an input (or a user's file) changed"
    if rc != 0:
        assert sorted(p.name for p in (tmp / "out").iterdir()) == listing, (
            "something was left in the output folder"
        )
    return rc


# ------------------------------------------------------------------ bad inputs
def _damage(kit, klass: str, role: str, where: Path) -> tuple[Path | None, bool]:
    """A damaged input of ``role`` for ``klass``: (path, readable damage that may be reported and read)."""
    suffix = {REC: ".mcap", TRAJ: ".tum", REF: ".tum", RELATIONS: ".relations", ROBOT: ".yaml",
              WORLD: ".yaml", IMAGES: ".png"}[role]  # fmt: skip
    p = where / f"hostile{suffix}"
    if klass == "missing":
        return where / f"missing{suffix}", False
    if klass == "empty_file":
        p.write_bytes(b"")
    elif klass == "empty_folder":
        p = where / "emptydir"
        p.mkdir()
    elif klass == "garbage":
        p.write_bytes(np.random.default_rng(17).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    elif klass == "png":
        p.write_bytes(PNG)
    elif klass == "wrong_format":
        if role in (REC, IMAGES):
            p = where / "notabag.bag" if role == REC else where / "images"
            if role == REC:
                p.write_text(_tum_text())
            else:
                p.mkdir()
                (p / "a.jpg").write_text("not an image")
        else:
            shutil.copy(next(kit[REC].glob("*.mcap")), p)
    elif klass == "cut_text":
        src = {
            TRAJ: kit[TRAJ],
            REF: kit[REF],
            RELATIONS: kit[RELATIONS],
            ROBOT: kit[ROBOT],
            WORLD: kit[WORLD],
        }
        raw = src[role].read_bytes()
        p.write_bytes(raw[: len(raw) // 2 + 7])
        return p, role in (TRAJ, REF, RELATIONS)
    elif klass == "cut_mcap":
        return _cut(next(kit[REC].glob("*.mcap")), where / "cut.mcap", 0.6), True
    elif klass == "cut_multichunk_mcap":  # many chunks: the ones before the cut are read
        return _cut(data.path("bags/room_spin/room_spin.mcap"), where / "half.mcap", 0.5), True
    elif klass == "cut_bag_folder":
        p = Path(shutil.copytree(kit[REC], where / "cutbag"))
        mcap = next(p.glob("*.mcap"))
        _cut(mcap, mcap, 0.6)
        return p, True
    elif klass == "cut_db3":
        return _cut(next(kit["db3bag"].glob("*.db3")), where / "cut.db3", 0.6), True
    elif klass == "cut_carmen":
        return _cut(kit["carmen"], where / "cut.clf", 0.5), True
    elif klass == "cut_carmen_bz2":
        (where / "full.clf.bz2").write_bytes(bz2.compress(kit["carmen"].read_bytes()))
        return _cut(where / "full.clf.bz2", where / "cut.clf.bz2", 0.5), True
    elif klass == "cut_ros1":
        if kit["ros1"] is None:
            return None, False
        return _cut(kit["ros1"], where / "cut.bag", 0.3), True
    elif klass == "ros1_broken_index":
        if kit["ros1"] is None:
            return None, False
        return Path(shutil.copy(kit["ros1"], where / "demo.bag")), True
    elif klass == "backwards_stamps":
        return Path(shutil.copytree(kit["backwards"], where / "backwards")), True
    return p, False


INPUT_CLASSES = ["missing", "empty_file", "empty_folder", "garbage", "png", "wrong_format"]
DAMAGE = {
    REC: ["cut_mcap", "cut_multichunk_mcap", "cut_bag_folder", "cut_db3", "cut_carmen", "cut_carmen_bz2", "cut_ros1", "ros1_broken_index",
          "backwards_stamps"],
    TRAJ: ["cut_text"], REF: ["cut_text"], RELATIONS: ["cut_text"], ROBOT: ["cut_text"], WORLD: ["cut_text"],
}  # fmt: skip


def _marks(cmd: str, klass: str):
    slow = cmd in SLOW_COMMANDS or klass in (
        "ros1_broken_index",
        "cut_ros1",
        "cut_multichunk_mcap",
        "odd_path",
        "leading_dash",
    )
    return [pytest.mark.slow] if slow else []


def _input_cases():
    for cmd in COMMANDS:
        for dest, role in ROLES[cmd].items():
            if role not in INPUT_ROLES:
                continue
            for klass in INPUT_CLASSES + DAMAGE.get(role, []):
                yield pytest.param(cmd, dest, klass, id=f"{cmd}:{dest}:{klass}", marks=_marks(cmd, klass))


@pytest.mark.parametrize(("cmd", "dest", "klass"), list(_input_cases()))
def test_bad_input(kit, tmp_path, capsys, cmd, dest, klass):
    role = ROLES[cmd][dest]
    extra = () if dest in _base_dests(cmd)[0] else (dest,)
    ins, outs = _setup(kit, cmd, tmp_path, extra)
    bad, readable = _damage(kit, klass, role, tmp_path / "in")
    if bad is None:
        msg = "real data rosbag1/laser_scan_matcher_demo.bag missing"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(msg)
        pytest.skip(msg)
    ins[dest] = bad
    names = [bad.name] + ([p.name for p in bad.iterdir()] if bad.is_dir() else [])
    case = Case(cmd, klass, dest, names=names, may_succeed=readable, must_warn=readable)
    if role == REC and cmd in ("ros play",):
        case.must_warn = False  # the player reports through the ROS logger
    _execute(case, _baseline(cmd, ins, outs), tmp_path, list(outs.values()), capsys)


# ------------------------------------------------------------------ outputs
OUTPUT_CLASSES = ["is_input", "inside_input", "symlink_to_input", "dotdot_to_input", "holds_input",
                  "under_a_file", "under_proc", "dev_full", "user_folder"]  # fmt: skip


def _output_cases():
    for cmd in COMMANDS:
        for dest, role in ROLES[cmd].items():
            if role not in (OUT_FILE, OUT_FOLDER):
                continue
            for klass in OUTPUT_CLASSES:
                if (klass == "dev_full" and role == OUT_FOLDER) or (
                    klass == "user_folder" and role == OUT_FILE
                ):
                    continue
                if klass in (
                    "is_input",
                    "inside_input",
                    "symlink_to_input",
                    "dotdot_to_input",
                    "holds_input",
                ):
                    if not _base_dests(cmd)[0]:
                        continue
                yield pytest.param(cmd, dest, klass, id=f"{cmd}:{dest}:{klass}", marks=_marks(cmd, klass))


def _full_device(where: Path) -> Path:
    """A character device like /dev/full (writes fail with ENOSPC) made in ``where`` where allowed.

    As root a broken writer could rename its temporary file over /dev/full
    itself; a private device node keeps such a failure inside the test.
    """
    where.mkdir(exist_ok=True)
    node = where / "full"
    try:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    except OSError:  # not root: /dev is not writable either, so /dev/full is safe
        return Path("/dev/full")
    return node


@pytest.mark.parametrize(("cmd", "dest", "klass"), list(_output_cases()))
def test_bad_output(kit, tmp_path, capsys, cmd, dest, klass):
    extra = () if dest in _base_dests(cmd)[1] else ()
    ins, outs = _setup(kit, cmd, tmp_path, extra)
    first = next(iter(ins.values()), None)
    if klass == "is_input":
        target = first
    elif klass == "inside_input":
        target = (first / "x.tum") if first.is_dir() else first.parent / first.name / "x.tum"
    elif klass == "symlink_to_input":
        target = tmp_path / "out" / "link"
        target.symlink_to(first)
    elif klass == "dotdot_to_input":
        (tmp_path / "in" / "sub").mkdir()
        target = tmp_path / "in" / "sub" / ".." / first.name
    elif klass == "holds_input":
        target = tmp_path / "in"
    elif klass == "under_a_file":
        (tmp_path / "user").mkdir()
        (tmp_path / "user" / "notes.txt").write_text("mine")
        target = tmp_path / "user" / "notes.txt" / "x.out"
    elif klass == "under_proc":
        target = Path("/proc/lego-slam-hostile/x.out")
    elif klass == "dev_full":
        target = _full_device(tmp_path / "user")
    else:  # user_folder: an existing folder that is no earlier output
        (tmp_path / "user").mkdir()
        (tmp_path / "user" / "notes.txt").write_text("mine")
        target = tmp_path / "user"
    outs[dest] = target
    case = Case(cmd, klass, dest, names=[str(target)])
    other = [p for d, p in outs.items() if d != dest]
    if klass == "user_folder" and cmd in ADDS_TO_FOLDER:  # may write beside the user's file, never over it
        rc, out, err = run(_baseline(cmd, ins, outs), capsys)
        assert_outcome(rc, out, err, Case(cmd, klass, dest, names=[str(target)], may_succeed=True), other)
        assert (target / "notes.txt").read_text() == "mine"
        return
    _execute(case, _baseline(cmd, ins, outs), tmp_path, other, capsys)


def _rerun_cases():
    for cmd in COMMANDS:
        ins, outs = _base_dests(cmd)
        if ins and outs and ROLES[cmd][ins[0]] in (REC, TRAJ, IMAGES):
            yield pytest.param(cmd, id=f"{cmd}:old_output_kept", marks=_marks(cmd, "old_output_kept"))


@pytest.mark.parametrize("cmd", list(_rerun_cases()))
def test_failed_run_keeps_the_old_output(kit, tmp_path, capsys, cmd):
    ins, outs = _setup(kit, cmd, tmp_path)
    rc, _, err = run(_baseline(cmd, ins, outs), capsys)
    assert rc == 0, err
    old = _tree(tmp_path / "out")
    first = next(iter(ins))
    garbage = tmp_path / "in" / "garbage.mcap"
    garbage.write_bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    ins[first] = garbage
    case = Case(cmd, "old_output_kept", first, names=[garbage.name])
    rc, out, err = run(_baseline(cmd, ins, outs), capsys)
    assert_outcome(rc, out, err, case, [])
    assert _tree(tmp_path / "out") == old, "the failed run changed the earlier output"


# ------------------------------------------------------------------ odd paths
def _odd_cases():
    for cmd in COMMANDS:
        if any(r in INPUT_ROLES or r in (OUT_FILE, OUT_FOLDER) for r in ROLES[cmd].values()):
            for klass in ("odd_path", "leading_dash"):
                if klass == "leading_dash" and not any(_flag(cmd, d) is None for d in _base_dests(cmd)[0]):
                    continue
                yield pytest.param(cmd, klass, id=f"{cmd}:{klass}", marks=_marks(cmd, klass))


def _content(root: Path) -> dict[str, str]:
    """Checksums of the outputs that do not embed the paths they were made from."""
    return {k: v for k, v in _tree(root).items() if not k.endswith((".yaml", ".json", ".png", ".mcap"))}


@pytest.mark.parametrize(("cmd", "klass"), list(_odd_cases()))
def test_odd_paths_give_the_same_output(kit, tmp_path, capsys, monkeypatch, cmd, klass):
    ins, outs = _setup(kit, cmd, tmp_path)
    rc, _, err = run(_baseline(cmd, ins, outs), capsys)
    if rc != 0:  # the baseline fails on purpose (e.g. no markers): the odd path must fail the same way
        expected = err
    odd = tmp_path / "in" / ("dir with spaces ü ñ 日本" if klass == "odd_path" else "-dash")
    odd_out = tmp_path / "out" / ("out with spaces é" if klass == "odd_path" else "-dash")
    odd.mkdir()
    odd_out.mkdir()
    ins2 = {d: Path(shutil.move(p, odd / (("-" if klass == "leading_dash" else "ünï ") + p.name)))
            for d, p in ins.items()}  # fmt: skip
    outs2 = {d: odd_out / p.name for d, p in outs.items()}
    monkeypatch.chdir(tmp_path / "in")
    if klass == "leading_dash":  # relative names starting with '-' after '--'
        ins2 = {d: Path(os.path.relpath(p)) if _flag(cmd, d) is None else p for d, p in ins2.items()}
    case = Case(cmd, klass, names=[p.name for p in ins2.values()], may_succeed=rc == 0)
    rc2 = _execute(case, _baseline(cmd, ins2, outs2), tmp_path, list(outs2.values()), capsys)
    assert rc2 == rc, "an odd path changed the outcome"
    if rc == 0:
        for d in outs:
            assert _content(outs2[d]) == _content(outs[d]), f"{d}: output differs with odd paths"
    else:
        assert expected


# ------------------------------------------------------------------ option values
def _option_cases():
    for cmd in COMMANDS:
        for flag, nargs, is_int in _numeric(cmd):
            values = ["-1", "0", "nan", "inf", "-inf", str(10**12) if is_int else "1e300"]
            if is_int:
                values.append("1.5")
            for v in values:
                yield pytest.param(cmd, flag, nargs, v, id=f"{cmd}:{flag}={v}", marks=_marks(cmd, "option"))


@pytest.mark.parametrize(("cmd", "flag", "nargs", "value"), list(_option_cases()))
def test_option_values(kit, tmp_path, capsys, cmd, flag, nargs, value):
    ins, outs = _setup(kit, cmd, tmp_path)
    argv = _baseline(cmd, ins, outs)
    argv = [a for i, a in enumerate(argv) if a != flag and (i == 0 or argv[i - 1] != flag)]  # drop EXTRA's
    cut = argv.index("--") if "--" in argv else len(argv)
    count = nargs if isinstance(nargs, int) else 1
    argv[cut:cut] = [flag, *[value] * count]
    refused = value in ("nan", "-inf", "-1", "1.5")  # never a valid value of any option of the kit
    case = Case(cmd, "option", flag, names=[flag] if refused else [], may_succeed=not refused)
    _execute(case, argv, tmp_path, list(outs.values()), capsys)


# ------------------------------------------------------------------ the parser table
def test_every_path_argument_has_a_role():
    """A new string option or positional must be classified (ROLES or NOT_PATHS) to join the matrix."""
    for cmd in COMMANDS:
        for a in _actions(cmd):
            if a.dest in ("help", "version", "_run") or a.nargs == 0 or a.choices is not None:
                continue
            if a.type is None and a.dest not in NOT_PATHS:
                assert a.dest in ROLES[cmd], f"{cmd}: {a.dest} has no role in ROLES"
        dests = {a.dest for a in _actions(cmd)}
        assert set(ROLES[cmd]) <= dests, f"{cmd}: ROLES names arguments the parser lacks"


# ------------------------------------------------------------------ subprocesses
def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "lego_slam", *args]


def _limit_file_size():  # runs in the child before exec: writes past 200 bytes fail with EFBIG
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (200, 200))


@pytest.mark.slow
@pytest.mark.parametrize("cmd", [c for c in COMMANDS if _base_dests(c)[1] and c not in ("figures",)])
def test_disk_full(kit, tmp_path, cmd):
    ins, outs = _setup(kit, cmd, tmp_path)
    before = _tree(tmp_path / "in")
    p = subprocess.run(_cli(*_baseline(cmd, ins, outs)), capture_output=True, text=True, timeout=120,
                       preexec_fn=_limit_file_size)  # fmt: skip
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == 2, p.stderr
    errors = [line for line in p.stderr.splitlines() if ": error: " in line]
    assert len(errors) == 1 and "File too large" in errors[0], p.stderr
    assert list((tmp_path / "out").iterdir()) == [] and _tree(tmp_path / "in") == before


@pytest.mark.slow
@pytest.mark.parametrize("cmd", ["info", "version", "evaluate"])
def test_closed_stdout_is_quiet(kit, tmp_path, cmd):
    """``lego-slam info BAG | head -1``: the reader goes away; no traceback, exit 0 or 141."""
    ins, outs = _setup(kit, cmd, tmp_path)
    proc = subprocess.Popen(_cli(*_baseline(cmd, ins, outs)), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # like head after its line: every write of the child fails
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) in (0, 141), err
    assert "Traceback" not in err and "Exception ignored" not in err, err


@pytest.mark.slow
def test_ctrl_c_is_one_line_and_leaves_nothing(tmp_path):
    bag = data.path("bags/room_loop")
    out = tmp_path / "slam"
    proc = subprocess.Popen(
        _cli("slam", str(bag), "--out", str(out), "--quiet"), stderr=subprocess.PIPE, text=True
    )
    time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, err
    assert err.strip().splitlines() == ["lego-slam slam: interrupted"], err
    assert list(tmp_path.iterdir()) == []


def test_debug_shows_the_traceback_of_an_internal_error(tmp_path, capsys, monkeypatch):
    import lego_slam.cli.version as version

    def boom(args):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(version, "run", boom)
    assert main(["version"]) == 1
    err = capsys.readouterr().err
    assert err.strip() == (
        "lego-slam version: internal error: RuntimeError: boom second line (run with --debug for the traceback)"
    )
    assert main(["--debug", "version"]) == 1
    assert "Traceback" in capsys.readouterr().err
