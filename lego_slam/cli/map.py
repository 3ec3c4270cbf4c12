"""``lego-slam map``: poses + lidar scans of a recording → a map Nav2 can load (PGM + YAML).

Poses, in order of preference:

- ``--poses traj.tum``: any TUM trajectory of ``base_link`` (ICP, pose graph,
  ground truth), interpolated to the scan times; ``--poses ground-truth``
  uses the recording's ``/ground_truth``;
- default: the recording's wheel odometry (``rec.odom()``), or the pose fields
  of CARMEN ``FLASER`` lines (already laser poses).

The laser's mount on the robot is the recording's TF chain from the base frame
(``--base-frame``, or the frame under ``odom``, ``base_link``, ``base_footprint``) to the
laser frame, any depth and orientation (a laser upside down is mirrored); a bag with TF
but no such chain is refused, one without any TF gets the identity with a warning.  Besides ``MAP.yaml`` + ``MAP.pgm`` (exactly as ``map_saver``
writes them) ``MAP.params.yaml`` records how the map was made: source,
poses, grid, sensor model, skipped scans, and the score with ``--world``.
Stamps that go backwards follow the kit's rule (:func:`lego_slam.slam.pipeline.usable_scans`):
scans in log order, a scan (or odometry pose) whose stamp is not after the previous
kept one is dropped, with one warning line giving the count.
The grid is the report's 20 × 20 m at 5 cm centred on the frame's
origin unless the trajectory leaves it; then a grid covering the whole
trajectory is chosen (``--size`` forces a centred grid, ``--grow`` grows on
demand instead).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict, replace

import numpy as np
import yaml

from ..core.atomic import atomic_files, check_target
from ..core.errors import MapError, RecordingError
from ..core.trajectory import Trajectory, dropped_line, increasing_index, read_tum
from ..grid import (
    GridSpec,
    MappingConfig,
    SensorModel,
    build_map,
    save_map,
    scan_poses,
    score_map,
    visible_truth,
    world_map,
    write_map_bag,
)
from ..io import open_recording
from ..io.frames import mount_note, robot_scans
from ..sim.world import load_world
from ._checks import (
    add_frame_options,
    add_topic_options,
    non_negative,
    non_negative_float_or_inf,
    positive,
    positive_float,
    positive_float_or_inf,
    read_input,
    refuse_overlap,
    warn_notes,
    warn_recording,
)

COMMAND = "map"
HELP = "build an occupancy-grid map (map_saver PGM + YAML) from a recording's scans and poses"
INPUTS = ("source", "poses", "world")
OUTPUTS = ("out",)
FOLDERS = ("bag",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source", metavar="SOURCE", help="recording: ROS 2 bag folder, ROS 1 .bag, CARMEN log"
    )
    parser.add_argument(
        "--out", required=True, metavar="MAP.yaml", help="map YAML to write (the .pgm goes beside it)"
    )
    parser.add_argument(
        "--poses",
        metavar="TUM|ground-truth",
        help="base_link trajectory (TUM file) or 'ground-truth' (default: wheel odometry / FLASER poses)",
    )
    add_topic_options(parser, ("scan", "odom"))
    add_frame_options(parser)
    parser.add_argument(
        "--resolution", type=positive_float, default=0.05, help="metres per cell (default 0.05)"
    )
    parser.add_argument(
        "--size", type=positive_float, nargs=2, metavar=("SX", "SY"), help="grid size in metres, centred"
    )
    parser.add_argument(
        "--grow", action="store_true", help="grow the grid on demand instead of sizing it first"
    )
    parser.add_argument("--model", choices=["auto", "urg", "sick"], default="auto",
                        help="sensor model preset (auto: sick for CARMEN logs, urg otherwise)")  # fmt: skip
    parser.add_argument(
        "--max-range",
        type=positive_float_or_inf,
        help="returns beyond this only clear free space (metres, > 0)",
    )
    parser.add_argument(
        "--clear-range",
        type=non_negative_float_or_inf,
        help="how far beams without a return clear (metres, 0: not at all)",
    )
    parser.add_argument("--no-deskew", action="store_true", help="one pose per scan instead of one per beam")
    parser.add_argument(
        "--flavor", choices=["nav2", "ros1"], default="nav2", help="which map_saver to imitate"
    )
    parser.add_argument(
        "--bag", metavar="DIR", help="also write the map as /map (nav_msgs/OccupancyGrid) into this bag"
    )
    parser.add_argument("--world", metavar="WORLD.yaml", help="score the map against this world's true map")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar (warnings still show)")


def _increasing_scans(scans):
    """``scans`` without those stamped at or before an earlier one, and ``(dropped, total)``."""
    keep = increasing_index(scans.stamps)
    if len(keep) == len(scans):
        return scans, (0, len(scans))
    per_scan = ("stamps", "ranges", "intensities", "poses", "odom_poses")
    cut = {k: getattr(scans, k)[keep] for k in per_scan if getattr(scans, k, None) is not None}
    return replace(scans, **cut), (len(scans) - len(keep), len(scans))


def _poses(args, rec, scans, mount):
    """Laser poses (start, end-or-None), the grid frame, and a description (``mount``: ``T_base_laser``)."""
    if args.poses is None and scans.poses is not None:
        return np.asarray(scans.poses, dtype=float), None, "odom", f"{scans.topic} pose fields"
    if args.poses is None:
        try:
            odom = rec.odom(args.odom_topic)
        except RecordingError as exc:
            raise RecordingError(
                f"{exc}; give the poses with --poses TRAJ.tum (e.g. ICP's trajectory)"
            ) from None
        traj, dropped = Trajectory.from_se2(odom.stamps, odom.poses, frame_id=odom.frame_id).increasing()
        what = f"wheel odometry {odom.topic}"
        if dropped:  # printed here, recorded in params.yaml's "poses"
            warn_notes(COMMAND, [dropped_line(f"{rec.path.name} {odom.topic}", dropped, len(odom.stamps))])
            what += f" ({dropped} poses with stamps out of order dropped)"
    elif args.poses in ("ground-truth", "ground_truth", "gt"):
        traj = rec.ground_truth
        if traj is None:
            raise MapError(f"{rec.path}: --poses ground-truth, but the recording has no /ground_truth")
        what = "ground truth"
    else:
        traj = read_input(read_tum, args.poses, "a TUM trajectory")
        what = f"trajectory {args.poses}"
    start, end = scan_poses(traj, scans, mount)
    if args.no_deskew:
        end = None
    if not np.isfinite(start).all(axis=1).any():
        raise MapError(f"{what} does not overlap the scans of {rec.path} in time")
    return start, end, traj.frame_id or "map", what


def run(args: argparse.Namespace) -> int:
    check_target(args.out)
    if args.bag:
        check_target(args.bag, directory=True)
    positive("--resolution", args.resolution, allow_inf=False)
    positive("--max-range", args.max_range)
    non_negative("--clear-range", args.clear_range, allow_inf=True)
    for size in args.size or ():
        positive("--size", size, allow_inf=False)
    out = check_target(args.out)
    pgm_path, params_path = out.with_suffix(".pgm"), out.with_name(out.stem + ".params.yaml")
    refuse_overlap(_paths(args, INPUTS), [args.out, pgm_path, params_path])
    world = read_input(load_world, args.world, "a world file") if args.world else None
    rec = open_recording(args.source)
    warnings = warn_recording(COMMAND, rec)
    recorded, dropped = _increasing_scans(rec.scan(args.topic))
    warnings += warn_notes(COMMAND, [dropped_line(f"{rec.path.name} {recorded.topic}", *dropped, "scans")]
                           if dropped[0] else [])  # fmt: skip
    scans, mount = robot_scans(rec, recorded, args.base_frame)
    warnings += warn_notes(COMMAND, [mount_note(rec, recorded, args.base_frame)])
    start, end, frame, what = _poses(args, rec, scans, mount)
    sick = args.model == "sick" or (args.model == "auto" and rec.format == "carmen")
    model = SensorModel.sick_lms() if sick else SensorModel()
    over = {}
    if args.max_range is not None:
        over["max_range"] = args.max_range
    if args.clear_range is not None:
        over["clear_range"] = args.clear_range
    if over:
        model = replace(model, **over)
    if args.size:
        spec = GridSpec.centred(tuple(args.size), args.resolution, frame_id=frame)
    else:
        spec = GridSpec.centred((20.0, 20.0), args.resolution, frame_id=frame)
        xy = start[np.isfinite(start).all(axis=1), :2]
        reach = min(model.max_range or scans.range_max, scans.range_max, 10.0)
        x0, x1, y0, y1 = spec.extent
        if not args.grow and (
            xy[:, 0].min() - reach < x0 or xy[:, 0].max() + reach > x1 or xy[:, 1].min() - reach < y0
            or xy[:, 1].max() + reach > y1
        ):  # fmt: skip
            spec = GridSpec.covering(xy, args.resolution, margin=reach, frame_id=frame)
    config = MappingConfig(spec=spec, model=model, auto_grow=args.grow)
    result = build_map(scans, start, poses_end=end, config=config, progress=not args.quiet)
    n_ok = int(result.integrated.sum())
    if n_ok == 0:
        raise MapError(f"{rec.path}: no scan could be integrated ({result.skipped})")
    grid = result.grid
    occ = grid.to_occupancy()
    yaml_path = out
    skipped = ", ".join(f"{v} {k}" for k, v in result.skipped.items())
    params = {
        "source": str(rec.path),
        "scan_topic": scans.topic,
        "poses": what,
        "deskewed": end is not None,
        "scans": {
            "total": dropped[1],
            "dropped_out_of_order": dropped[0],
            "integrated": n_ok,
            "skipped": dict(result.skipped),
        },  # fmt: skip
        "grid": {
            "width": grid.spec.width,
            "height": grid.spec.height,
            "resolution": grid.spec.resolution,
            "origin": list(grid.spec.origin),
            "frame_id": grid.spec.frame_id,
            "auto_grow": bool(args.grow),
        },
        "sensor_model": asdict(model),
        "map_file_flavor": args.flavor,
        "warnings": warnings,
    }
    if args.bag:
        stamp = float(scans.stamps[np.flatnonzero(result.integrated)[-1]])
        write_map_bag(args.bag, occ, grid.spec, stamp=stamp)
        print(f"map: /map written to {args.bag}")
    if args.world:
        if frame != "map":
            print(f"map: not scored: the map is in frame {frame!r}, the world in 'map'", file=sys.stderr)
        else:
            truth = world_map(world, grid.spec)
            truth = visible_truth(truth, grid.spec, start[::5], model.max_range or scans.range_max)
            score = score_map(occ, truth)
            params["score"] = {"world": str(args.world), **score.as_dict()}
            print(f"map: {score}")
    with atomic_files(out, pgm_path, params_path) as (tmp_yaml, _tmp_pgm, tmp_params):
        save_map(tmp_yaml, occ, grid.spec, flavor=args.flavor)  # the .pgm goes beside it
        tmp_params.write_text(yaml.safe_dump(params, sort_keys=False))
    print(
        f"map: {n_ok} of {len(scans)} scans ({what}{'; skipped ' + skipped if skipped else ''}), "
        f"{grid.spec.width} x {grid.spec.height} cells at {grid.spec.resolution:g} m in frame "
        f"{grid.spec.frame_id} -> {yaml_path}, {pgm_path}"
    )
    return 0


def _paths(args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
    """The paths among ``args``' ``names`` that are given."""
    return [str(getattr(args, n)) for n in names if getattr(args, n, None)]
