"""Checks every sub-command shares: option ranges, outputs that would land on an input, damage notes.

* Range checks of command-line values raise one clear
  :class:`~lego_slam.core.errors.ConfigError` naming the option
  (:func:`positive`, :func:`non_negative`, :func:`at_least`); the ``*_float``
  and ``*_int`` functions are the same checks as argparse ``type=``
  validators, so a bad value is refused while the command line is parsed.
* :func:`refuse_overlap` refuses an output that resolves (symlinks, ``..``)
  to an input, lies inside an input folder or bag, or would replace a folder
  holding an input; :mod:`lego_slam.cli` calls it before a command reads or
  writes anything.
* :func:`warn_recording` prints what a reader repaired or skipped.

A bad value ends in one line on stderr and exit code 2 (see :mod:`lego_slam.cli`)
with nothing written at ``--out``.

Examples
--------
>>> positive("--max-distance", 0.5)
0.5
>>> positive("--max-distance", -1.0)
Traceback (most recent call last):
...
lego_slam.core.errors.ConfigError: --max-distance must be positive, got -1
>>> at_least("--max-iterations", 0, 1)
Traceback (most recent call last):
...
lego_slam.core.errors.ConfigError: --max-iterations must be at least 1, got 0
>>> positive_float("2.5")
2.5
>>> positive_float("nan")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: must be a finite positive number, got nan
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import yaml

from ..core.errors import ConfigError, InputFileError, OutputPathError

__all__ = [
    "positive",
    "non_negative",
    "at_least",
    "float_in",
    "int_in",
    "positive_float",
    "positive_float_or_inf",
    "non_negative_float",
    "non_negative_float_or_inf",
    "positive_int",
    "positive_float_up_to",
    "non_negative_int",
    "refuse_overlap",
    "read_input",
    "writable",
    "warn_recording",
    "increasing",
]


def positive(option: str, value: float | None, *, allow_inf: bool = True) -> float | None:
    """``value`` if it is > 0 (``+inf`` only with ``allow_inf``) or None; else raise ConfigError."""
    if value is None:
        return None
    if not value > 0 or (math.isinf(value) and not allow_inf):
        raise ConfigError(
            f"{option} must be {'positive' if allow_inf else 'a finite positive number'}, got {value:g}"
        )
    return value


def non_negative(option: str, value: float | None, *, allow_inf: bool = False) -> float | None:
    """``value`` if it is >= 0 (finite unless ``allow_inf``) or None; else raise ConfigError."""
    if value is None:
        return None
    if not value >= 0 or (math.isinf(value) and not allow_inf):
        what = "zero or positive" if allow_inf else "a finite number >= 0"
        raise ConfigError(f"{option} must be {what}, got {value:g}")
    return value


def at_least(option: str, value: int | None, minimum: int) -> int | None:
    """``value`` if it is >= ``minimum`` or None; else raise ConfigError."""
    if value is None:
        return None
    if value < minimum:
        raise ConfigError(f"{option} must be at least {minimum}, got {value}")
    return value


# ----------------------------------------------------------- argparse types
def _typed(convert: Callable[[str], float], rule: Callable[[float], str | None], name: str):
    """An argparse ``type=``: ``convert(text)``, refused with "must be ..." when ``rule`` names a problem.

    The message reads like :func:`positive`'s once :mod:`lego_slam.cli`'s
    parser puts the option in front ("--x must be ..., got ...").
    """

    def parse(text: str):
        try:
            value = convert(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be a {name}, got {text!r}") from None
        problem = rule(value)
        if problem:
            shown = f"{value:g}" if isinstance(value, float) else str(value)
            raise argparse.ArgumentTypeError(f"must be {problem}, got {shown}")
        return value

    parse.__name__ = name  # argparse names the type in "invalid ... value"
    return parse


def float_in(low: float, high: float) -> Callable[[str], float]:
    """An argparse ``type=``: a number in ``[low, high]`` (never NaN).

    Examples
    --------
    >>> float_in(0.0, 1.0)("1")
    1.0
    >>> float_in(0.0, 1.0)("2")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be a number from 0 to 1, got 2
    """

    def rule(v: float) -> str | None:
        return None if low <= v <= high else f"a number from {low:g} to {high:g}"

    return _typed(float, rule, "number")


def int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse ``type=``: a whole number ``>= low`` (and ``<= high`` when given).

    Examples
    --------
    >>> int_in(1)("3")
    3
    >>> int_in(1, 10)("11")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be at most 10, got 11
    """

    def rule(v: int) -> str | None:
        if v < low:
            return f"at least {low}"
        return None if high is None or v <= high else f"at most {high}"

    return _typed(int, rule, "whole number")


def _rule(ok: Callable[[float], bool], what: str) -> Callable[[float], str | None]:
    return lambda v: None if ok(v) else what


positive_float = _typed(float, _rule(lambda v: 0 < v < math.inf, "a finite positive number"), "number")
positive_float_or_inf = _typed(float, _rule(lambda v: v > 0, "positive"), "number")
non_negative_float = _typed(float, _rule(lambda v: 0 <= v < math.inf, "a finite number >= 0"), "number")
non_negative_float_or_inf = _typed(float, _rule(lambda v: v >= 0, "zero or positive"), "number")
positive_int = int_in(1)


def positive_float_up_to(high: float) -> Callable[[str], float]:
    """An argparse ``type=``: a number in ``(0, high]``.

    Examples
    --------
    >>> positive_float_up_to(100.0)("1e9")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be at most 100, got 1e+09
    """

    def rule(v: float) -> str | None:
        if not 0 < v < math.inf:
            return "a finite positive number"
        return None if v <= high else f"at most {high:g}"

    return _typed(float, rule, "number")


non_negative_int = int_in(0)


# ------------------------------------------------------------------ overlap
def _real(path: str | os.PathLike[str]) -> Path:
    """``path`` with every symlink and ``..`` resolved (the part that does not exist kept as given)."""
    return Path(os.path.realpath(os.path.abspath(os.fspath(path))))


def _protected(path: Path) -> Path:
    """The folder or file an input occupies: a bag's storage file stands for its bag folder."""
    if path.is_file() and (path.parent / "metadata.yaml").is_file():
        return path.parent
    return path


def _inside(child: Path, parent: Path) -> bool:
    return child == parent or parent in child.parents


def refuse_overlap(
    inputs: Iterable[str | os.PathLike[str]],
    outputs: Iterable[str | os.PathLike[str]],
    folders: Iterable[str | os.PathLike[str]] = (),
) -> None:
    """Raise :class:`OutputPathError` if an output would overwrite or sit inside an input.

    Parameters
    ----------
    inputs : paths
        Files and folders the command reads (paths that do not exist are ignored).
    outputs : paths
        Files the command writes.
    folders : paths
        Folders the command writes as a whole: besides the checks of
        ``outputs``, none may hold an input (replacing it would delete the input).

    Every path is resolved first (symlinks, ``..``), so another spelling of
    an input is caught too.  Two outputs on one path are refused as well.
    """
    ins = [(p, _protected(_real(p))) for p in inputs if p is not None and os.path.lexists(p)]
    seen: dict[Path, str] = {}
    for out, is_folder in [(o, False) for o in outputs if o] + [(f, True) for f in folders if f]:
        real = _real(out)
        if real in seen:
            raise OutputPathError(f"{out}: given twice as an output (also as {seen[real]})")
        seen[real] = str(out)
        for given, area in ins:
            if real == _real(given):
                raise OutputPathError(f"{out}: is the input {given}; write the output elsewhere")
            if _inside(real, area):
                raise OutputPathError(f"{out}: is inside the input {area}; write the output elsewhere")
            if is_folder and _inside(area, real):
                raise OutputPathError(
                    f"{out}: the output folder holds the input {given} and would replace it; "
                    "choose another folder"
                )


def writable(path: str | os.PathLike[str]) -> None:
    """Raise :class:`OutputPathError` unless an output can be created at ``path``.

    Tries what the atomic writers will do, in the nearest folder that
    exists: create a temporary folder there and remove it again.  Checked
    before the work, so that a second output that cannot be written (under
    ``/proc``, on a read-only file system) does not leave the first one behind.
    """
    parent = _real(path).parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return  # check_target names the file in the way
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".lego-slam-probe.", dir=parent))
    except OSError as exc:
        raise OutputPathError(f"{path}: cannot write there ({exc.strerror or type(exc).__name__})") from None


def read_input(reader: Callable, path: str | os.PathLike[str], what: str):
    """``reader(path)``, with a file that is not text or not YAML refused in one line naming it.

    Parameters
    ----------
    reader : callable
        Reads the file (e.g. :func:`~lego_slam.core.trajectory.read_tum`).
    path : path
        The input file.
    what : str
        What the file should be ("a TUM trajectory"), for the message.
    """
    try:
        return reader(path)
    except UnicodeDecodeError:
        raise InputFileError(f"{path}: not a text file ({what} expected)") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise InputFileError(f"{path}: not valid YAML{at} ({what} expected)") from None


# ----------------------------------------------------------------- warnings
def increasing(command: str, traj, source: str) -> tuple[object, list[str]]:
    """``traj`` without the poses whose stamp is not later than every earlier one, and the warning said.

    A TUM file needs strictly increasing stamps; a recording whose stamps go
    backwards would otherwise give a file nothing can read back.  The
    dropped poses are reported on stderr (one line) and returned as a list
    of warnings for the output's metadata.
    """
    stamps = [float(t) for t in traj.stamps]
    keep, latest = [], -math.inf
    for i, t in enumerate(stamps):
        if t > latest:
            keep.append(i)
            latest = t
    dropped = len(stamps) - len(keep)
    if not dropped:
        return traj, []
    line = (
        f"{Path(source).name}: {dropped} of {len(stamps)} poses dropped: their stamps go backwards "
        "(a TUM file needs increasing stamps)"
    )
    print(f"lego-slam {command}: warning: {line}", file=sys.stderr)
    return traj.subset(keep), [line]  # an index list selects like an index array


def warn_recording(command: str, rec) -> list[str]:
    """Print each of ``rec.warnings`` (what the reader repaired or skipped) to stderr; return them.

    One line each, ``lego-slam CMD: warning: NAME: ...``; printed even with
    ``--quiet`` (that silences progress, never damage).
    """
    name = rec.path.name
    lines = [w if w.startswith(name) else f"{name}: {w}" for w in rec.warnings]
    for line in lines:
        print(f"lego-slam {command}: warning: {line}", file=sys.stderr)
    return lines


# ------------------------------------------------------------ robot options
#: topic options: kind → (flags, dest, help)
TOPIC_OPTIONS = {
    "scan": (("--scan-topic", "--topic"), "topic", "sensor_msgs/LaserScan topic"),
    "odom": (("--odom-topic",), "odom_topic", "nav_msgs/Odometry topic of the robot's own odometry"),
    "joints": (("--joints-topic",), "joints_topic", "sensor_msgs/JointState topic of the wheels"),
    "image": (("--image-topic",), "image_topic", "camera image topic (Image or CompressedImage)"),
    "camera_info": (("--camera-info-topic",), "camera_info_topic", "sensor_msgs/CameraInfo topic"),
}


def add_topic_options(parser, kinds: tuple[str, ...]) -> None:
    """``--scan-topic`` (alias ``--topic``), ``--odom-topic``, ... for the ``kinds`` a command reads.

    Each defaults to the recording's only topic of that type; of several, the
    command stops listing them.
    """
    for kind in kinds:
        flags, dest, what = TOPIC_OPTIONS[kind]
        parser.add_argument(*flags, dest=dest, metavar="TOPIC",
                            help=f"{what} (default: the only one; several: stop and list them)")  # fmt: skip


def add_frame_options(parser, *, robot: bool = False) -> None:
    """``--base-frame`` (and ``--robot PROFILE`` when ``robot``) for commands that place sensors on the robot."""
    parser.add_argument(
        "--base-frame",
        metavar="FRAME",
        help="the robot's base frame in the recording's TF (default: the frame under odom, "
        "base_link or base_footprint)",
    )
    if robot:
        parser.add_argument(
            "--robot",
            metavar="PROFILE",
            help="robot profile for the wheel joints and geometry: a name (ev3, turtlebot3_burger, "
            "turtlebot3_waffle) or a YAML file (default: the profile of the recording's joint names)",
        )


def warn_notes(command: str, notes) -> list[str]:
    """Print each of ``notes`` (choices the run made for the user) to stderr as a warning; return them."""
    lines = [str(n) for n in notes if n]
    for line in lines:
        print(f"lego-slam {command}: warning: {line}", file=sys.stderr)
    return lines
