"""``lego-slam groundtruth``: write a recording's ``/ground_truth`` as a TUM trajectory file."""

from __future__ import annotations

import argparse

from ..core.atomic import check_target
from ..core.errors import RecordingError
from ..core.trajectory import write_tum
from ..io import open_recording
from ._checks import increasing, warn_recording

COMMAND = "groundtruth"
HELP = "write the ground truth (/ground_truth, base_link in map) of a recording as a TUM file"
INPUTS = ("source",)
OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source", metavar="SOURCE", help="recording (ROS 2 bag folder, .mcap, .db3, ROS 1 .bag)"
    )
    parser.add_argument("--out", required=True, help="TUM file to write (t x y z qx qy qz qw)")


def run(args: argparse.Namespace) -> int:
    check_target(args.out)
    rec = open_recording(args.source)
    warn_recording(COMMAND, rec)
    gt = rec.ground_truth
    if gt is None or len(gt) == 0:
        topics = ", ".join(t.name for t in rec.topics)
        raise RecordingError(f"{args.source}: no /ground_truth poses (topics: {topics})")
    gt, _ = increasing(COMMAND, gt, args.source)
    write_tum(args.out, gt)
    if not args.quiet:
        print(f"wrote {len(gt)} poses ({gt.duration:.1f} s, {gt.path_length:.2f} m) to {args.out}")
    return 0
