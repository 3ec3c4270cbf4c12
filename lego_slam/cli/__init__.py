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
    does the work and returns the exit code.

Errors of the kit (:class:`lego_slam.core.errors.LegoSlamError`) and missing
files become one line on stderr and exit code 2; nothing else is caught.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import pkgutil
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from .. import __version__
from ..core.errors import LegoSlamError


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
    parser = argparse.ArgumentParser(
        prog="lego-slam",
        description="Localisation and mapping on a LEGO EV3 robot: the kit's command line.",
    )
    parser.add_argument("--version", action="version", version=f"lego-slam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in sorted(_command_modules(command), key=lambda m: m.COMMAND):
        p = sub.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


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
    parser = argparse.ArgumentParser(
        prog="lego-slam",
        description="Localisation and mapping on a LEGO EV3 robot: the kit's command line.",
    )
    parser.add_argument("--version", action="version", version=f"lego-slam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command, help_line in _summaries().items():
        sub.add_parser(command, help=help_line, description=help_line)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``lego-slam`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and not argv[0].startswith("-") else None
    # import only the command that runs; the listing (--help, a typo) comes from the sources
    parser = build_parser(command) if command in _summaries() else _listing_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except LegoSlamError as exc:
        print(f"lego-slam {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as exc:
        print(f"lego-slam {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lego-slam {args.command}: interrupted", file=sys.stderr)
        return 130
