"""``lego-slam figures --out DIR``: every figure of the report and the comparison plots, from the bundled data.

Writes PNG/GIF files with stable names (see :mod:`lego_slam.report.figures`) and an
index ``figures.md`` into ``DIR``, each file atomically.  ``--only`` rebuilds a few.
"""

from __future__ import annotations

import argparse

from ..core.errors import LegoSlamError
from ..report.figures import FIGURES, make_figures
from ._checks import int_in

COMMAND = "figures"
HELP = "regenerate the report's figures and the comparison plots (PNG/GIF + figures.md) from the bundled data"
FOLDERS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", metavar="DIR", help="output folder (created if missing; required unless --list)"
    )
    parser.add_argument("--only", nargs="+", metavar="NAME", help="only these figures (file names or stems)")
    parser.add_argument(
        "--dpi", type=int_in(20, 1200), default=80, help="PNG resolution, 20..1200 (default 80)"
    )
    parser.add_argument("--list", action="store_true", help="list the figures and exit")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars (warnings still show)")


def run(args: argparse.Namespace) -> int:
    import matplotlib  # matplotlib: slow to import

    matplotlib.use("Agg")

    if args.list:
        for f in FIGURES:
            print(f"{f.filename:32s} {f.caption}")
        return 0
    if not args.out:
        raise LegoSlamError("--out DIR is required (or --list)")
    if args.dpi < 20:
        raise LegoSlamError(f"--dpi must be at least 20, got {args.dpi}")
    try:
        paths = make_figures(args.out, only=args.only, dpi=args.dpi, progress=not args.quiet)
    except ValueError as exc:
        raise LegoSlamError(str(exc)) from None
    total = sum(p.stat().st_size for p in paths)
    print(f"figures: {len(paths) - 1} figures + {paths[-1].name} ({total / 1e6:.1f} MB) -> {args.out}")
    return 0
