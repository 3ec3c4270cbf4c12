"""The ``lego-slam`` command line.

Each sub-command lives in its own module of this package and is found
automatically: a module ``lego_slam/cli/<name>.py`` that defines

``COMMAND`` : str
    the sub-command's name (``"info"``, ``"icp"``, ...),
``HELP`` : str
    one line for ``lego-slam --help``,
``add_arguments(parser)``
    adds its options to an :class:`argparse.ArgumentParser`,
``run(args) -> int``
    does the work and returns the exit code,

and, where it reads or writes files, ``INPUTS``, ``OUTPUTS`` and ``FOLDERS``:
the ``args`` names of its input paths, output files and output folders.
Before ``run`` an output that resolves to an input, lies inside one or (a
folder) holds one is refused (:func:`lego_slam.cli._checks.refuse_overlap`).

How a run ends:

* a bad command line: one line (a value out of range: ``lego-slam CMD: error: --x must be
  ..., got ...``), exit 2; the ranges are argparse ``type=`` checks of :mod:`._checks`;
* an error of the kit (:class:`~lego_slam.core.errors.LegoSlamError`) or of
  the system (a missing file, a full disk): one line naming the file, exit 2;
* Ctrl-C: ``lego-slam CMD: interrupted``, exit 130;
* stdout closed early (``lego-slam info BAG | head -1``): quietly, exit 141;
* anything else: ``lego-slam CMD: internal error: ExcType: message (run with
  --debug for the traceback)``, exit 1; ``--debug`` (before or after the
  command name) shows the traceback instead.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import os
import pkgutil
import re
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from .. import __version__
from ..core.errors import LegoSlamError
from ._checks import refuse_overlap, writable

_DEBUG_HELP = "show the Python traceback of an unexpected error"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit 2), like every other error of the CLI."""

    def error(self, message: str):
        bad_value = re.fullmatch(r"argument (?:\S+/)?(\S+): (must be .*)", message)
        if bad_value:  # a type= check: "--x must be ..., got ...", like the checks in run()
            self.exit(2, f"{self.prog}: error: {bad_value[1]} {bad_value[2]}\n")
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _command_modules(only: str | None = None) -> list[ModuleType]:
    """The command modules of this package (just ``only``'s, when it names one)."""
    names = [m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")]
    if only in names:
        names = [only]
    modules = []
    for name in sorted(names):
        module = importlib.import_module(f"{__name__}.{name}")
        if hasattr(module, "COMMAND") and hasattr(module, "run"):
            modules.append(module)
    return modules


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered.

    With ``command`` naming one (``"slam"``), only that one is registered, so
    that running a command imports its own module and not all the others.
    """
    parser = _Parser(
        prog="lego-slam",
        description="Localisation and mapping on a LEGO EV3 robot: the kit's command line.",
    )
    parser.add_argument("--version", action="version", version=f"lego-slam {__version__}")
    parser.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in sorted(_command_modules(command), key=lambda m: m.COMMAND):
        p = sub.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
        _add_conventions(p)
        p.set_defaults(_run=module.run, _module=module)
    return parser


def _add_conventions(parser: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` and ``--version`` on a command and on each of its sub-commands (``ros play``, ...).

    A command that defines ``--quiet`` itself keeps its own meaning and help;
    elsewhere ``-q`` silences progress and summary lines (never warnings,
    errors or the report a command exists to print).
    """
    children = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for action in children:
        for child in dict.fromkeys(action.choices.values()):
            _add_conventions(child)
    known = parser._option_string_actions
    if "--quiet" not in known:
        flags = ("-q", "--quiet") if "-q" not in known else ("--quiet",)
        parser.add_argument(
            *flags, action="store_true", help="no progress or summary lines (warnings still show)"
        )
    if "--version" not in known:
        parser.add_argument("--version", action="version", version=f"lego-slam {__version__}")


def _summaries() -> dict[str, str]:
    """``{COMMAND: HELP}`` of every command module, read from the source (nothing is imported)."""
    out = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        tree = ast.parse((Path(__path__[0]) / f"{info.name}.py").read_text())
        values = {
            target.id: node.value.value
            for node in tree.body
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
            for target in node.targets
            if isinstance(target, ast.Name) and target.id in ("COMMAND", "HELP")
        }
        if "COMMAND" in values:
            out[values["COMMAND"]] = values.get("HELP", "")
    return dict(sorted(out.items()))


def _listing_parser() -> argparse.ArgumentParser:
    """The top-level parser for ``lego-slam --help`` and mistyped commands: names and help lines only."""
    parser = _Parser(
        prog="lego-slam",
        description="Localisation and mapping on a LEGO EV3 robot: the kit's command line.",
    )
    parser.add_argument("--version", action="version", version=f"lego-slam {__version__}")
    parser.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command, help_line in _summaries().items():
        sub.add_parser(command, help=help_line, description=help_line)
    return parser


def _paths(args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
    """The paths ``args`` holds under ``names`` (an option may hold one path or a list)."""
    out: list[str] = []
    for name in names:
        value = getattr(args, name, None)
        if isinstance(value, (list, tuple)):
            out.extend(str(v) for v in value if v)
        elif value:
            out.append(str(value))
    return out


def _check_paths(args: argparse.Namespace) -> None:
    """Refuse outputs on, inside or around the inputs (see :func:`refuse_overlap`)."""
    module = getattr(args, "_module", None)
    if module is None:
        return
    outputs = _paths(args, getattr(module, "OUTPUTS", ()))
    folders = _paths(args, getattr(module, "FOLDERS", ()))
    refuse_overlap(_paths(args, getattr(module, "INPUTS", ())), outputs, folders)
    for path in outputs + folders:
        writable(path)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (captured)
        pass


def _os_error(exc: OSError) -> str:
    """One line for a system error: the file and the problem."""
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc) or type(exc).__name__


def _one_line(message: str) -> str:
    """``message`` on one line (a library's multi-line message joined with spaces)."""
    return " ".join(line.strip() for line in message.splitlines() if line.strip())


def _run(args: argparse.Namespace, debug: bool) -> int:
    """Run the parsed command; every way it ends becomes an exit code (see the module docstring)."""
    name = args.command
    try:
        _check_paths(args)
        code = int(args._run(args) or 0)
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # the reader of stdout went away (| head): nothing more to say
        _silence_stdout()
        return 141
    except LegoSlamError as exc:
        print(f"lego-slam {name}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"lego-slam {name}: error: {_one_line(_os_error(exc))}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"lego-slam {name}: error: out of memory", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lego-slam {name}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            traceback.print_exc()
        else:
            detail = _one_line(str(exc))
            print(
                f"lego-slam {name}: internal error: {type(exc).__name__}: {detail} "
                "(run with --debug for the traceback)",
                file=sys.stderr,
            )
        return 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``lego-slam`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = False
    while argv and argv[0] == "--debug":  # the global switch, before the command name
        debug = True
        argv.pop(0)
    command = argv[0] if argv and not argv[0].startswith("-") else None
    # import only the command that runs; the listing (--help, a typo) comes from the sources
    parser = build_parser(command) if command in _summaries() else _listing_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version or a bad command line (one line on stderr)
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return 2
    return _run(args, debug or bool(getattr(args, "debug", False)))
