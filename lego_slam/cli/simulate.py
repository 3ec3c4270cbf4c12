"""``lego-slam simulate``: drive the simulated EV3 through a scenario and record it as a ROS 2 bag."""

from __future__ import annotations

import argparse
import shlex

from ..core import data
from ..sim.record import check_replaceable, record
from ..sim.world import load_world
from ._checks import at_least, non_negative_int, positive, positive_float_up_to, read_input

COMMAND = "simulate"
HELP = "simulate the EV3 robot in a world file and record a ROS 2 bag (or calibration images)"
INPUTS = ("world",)
FOLDERS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--world", default=None, help="world YAML file (default: the bundled data/worlds/room.yaml)"
    )
    parser.add_argument(
        "--scenario",
        default="loop",
        help="loop (1.5-3 min drive), spin (380 deg on the spot), short (a few seconds) "
        "or calibration (board images, not a bag); default loop",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of every random process, >= 0 (default 0)"
    )
    parser.add_argument("--out", required=True, help="output folder (a bag folder with truth.yaml inside)")
    parser.add_argument("--no-camera", action="store_true", help="leave out the camera (much faster)")
    parser.add_argument(
        "--camera-fps",
        type=positive_float_up_to(1000.0),
        default=None,
        help="override the scenario's frame rate, Hz (0 < fps <= 1000)",
    )
    parser.add_argument(
        "--storage", default="mcap", choices=["mcap", "sqlite3"], help="bag storage (default mcap)"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")


def _command_line(args: argparse.Namespace) -> str:
    """The canonical command that reproduces this output (recorded in ``truth.yaml``)."""
    parts = ["lego-slam", "simulate"]
    if args.world:
        parts += ["--world", str(args.world)]
    parts += ["--scenario", args.scenario, "--seed", str(args.seed), "--out", str(args.out)]
    if args.no_camera:
        parts.append("--no-camera")
    if args.camera_fps is not None:
        parts += ["--camera-fps", f"{args.camera_fps:g}"]
    if args.storage != "mcap":
        parts += ["--storage", args.storage]
    return " ".join(shlex.quote(p) for p in parts)


def run(args: argparse.Namespace) -> int:
    at_least("--seed", args.seed, 0)
    positive("--camera-fps", args.camera_fps, allow_inf=False)

    world_path = args.world or data.path("worlds/room.yaml")
    world = read_input(load_world, world_path, "a world file")
    command = _command_line(args)
    if args.scenario == "calibration":
        from ..sim.boards import write_calibration_set  # cv2: slow to import

        check_replaceable(args.out, ("truth.yaml",))
        out = write_calibration_set(args.out, world.camera, rng=args.seed)
        if not args.quiet:
            print(f"wrote calibration images to {out}")
        return 0

    sim = record(
        world,
        args.scenario,
        args.seed,
        args.out,
        camera=not args.no_camera,
        camera_fps=args.camera_fps,
        storage=args.storage,
        command=command,
        progress=not args.quiet,
    )
    if not args.quiet:
        print(
            f"wrote {args.out}: {sim.scenario.name}, {sim.drive.duration:.1f} s, "
            f"{sim.drive.path_length():.2f} m, {len(sim.scan_stamps)} scans, {len(sim.images)} frames"
        )
    return 0
