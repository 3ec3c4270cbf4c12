"""``lego-slam icp``: lidar odometry (scan matching) over a recording, written as a TUM trajectory."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

from ..core.atomic import check_target, write_text
from ..core.errors import ConfigError
from ..core.trajectory import write_tum
from ..io import open_recording
from ..io.frames import mount_note, robot_scans
from ._checks import (
    add_frame_options,
    add_topic_options,
    at_least,
    increasing,
    int_in,
    non_negative,
    non_negative_float,
    positive,
    positive_float_or_inf,
    warn_notes,
    warn_recording,
)

COMMAND = "icp"
HELP = "lidar odometry by ICP scan matching (scan-to-scan or scan-to-map) into a TUM trajectory"
INPUTS = ("source",)
OUTPUTS = ("out", "save_config")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source", metavar="SOURCE", help="recording: ROS 2 bag folder, ROS 1 .bag, CARMEN .clf/.log[.gz|.bz2]"
    )
    parser.add_argument("--out", required=True, help="output TUM file (written atomically)")
    parser.add_argument(
        "--preset",
        choices=("auto", "default", "carmen"),
        default="auto",
        help="parameter set: 'carmen' for sparse 180-beam logs (auto: by the recording's format)",
    )
    parser.add_argument("--method", choices=("p2p", "p2l"), default="p2l", help="point-to-point or PL-ICP")
    parser.add_argument(
        "--mode",
        choices=("scan2scan", "scan2map"),
        default="scan2map",
        help="match the previous scan or a local map",
    )
    parser.add_argument(
        "--correspondence", choices=("nn", "unique", "mutual"), default=None, help="correspondence rule"
    )
    parser.add_argument(
        "--max-distance",
        type=positive_float_or_inf,
        default=None,
        help="correspondence rejection distance, m (> 0)",
    )
    parser.add_argument(
        "--max-iterations",
        type=int_in(1, 100_000),
        default=None,
        help="most ICP iterations per scan (default: the preset's)",
    )
    parser.add_argument(
        "--voxel", type=non_negative_float, default=None, help="voxel filter of each scan, m (0: none)"
    )
    parser.add_argument(
        "--prior",
        choices=("auto", "odom", "constant_velocity", "none"),
        default="auto",
        help="initial guess: wheel odometry when present (auto), constant velocity, or none",
    )
    add_topic_options(parser, ("scan", "odom"))
    add_frame_options(parser)
    parser.add_argument("--save-config", help="write the parameters used to this JSON file")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar (warnings still show)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary instead of text")


def run(args: argparse.Namespace) -> int:
    from ..icp.odometry import LidarOdometryConfig, lidar_odometry  # scipy: slow to import
    from ..slam.pipeline import odometry_prior  # scipy: slow to import

    check_target(args.out)
    if args.save_config:
        check_target(args.save_config)
    positive("--max-distance", args.max_distance)
    at_least("--max-iterations", args.max_iterations, 1)
    non_negative("--voxel", args.voxel)
    rec = open_recording(args.source)
    warnings = warn_recording(COMMAND, rec)
    preset = args.preset
    if preset == "auto":
        preset = "carmen" if rec.format == "carmen" else "default"
    icp_changes = {"method": args.method}
    if args.correspondence is not None:
        icp_changes["correspondence"] = args.correspondence
    if args.max_distance is not None:
        icp_changes["max_distance"] = args.max_distance
    if args.max_iterations is not None:
        icp_changes["max_iterations"] = args.max_iterations
    try:
        cfg = replace(LidarOdometryConfig.preset(preset), mode=args.mode, prior=args.prior)
        cfg = replace(cfg, icp=cfg.icp.with_(**icp_changes))
        if args.voxel is not None:
            cfg = replace(cfg, voxel=args.voxel)
    except ConfigError:
        raise
    except ValueError as exc:  # LidarOdometryConfig's own checks raise a plain ValueError
        raise ConfigError(str(exc)) from None

    scans = rec.scan(args.topic)
    upright, mount = robot_scans(rec, scans, args.base_frame)
    warnings += warn_notes(COMMAND, [mount_note(rec, scans, args.base_frame)])
    prior = odometry_prior(rec, scans, args.odom_topic) if args.prior != "constant_velocity" else None
    res = lidar_odometry(upright, odom_poses=prior, mount=mount, config=cfg, progress=not args.quiet)
    traj, dropped = increasing(
        COMMAND, res.trajectory.with_name(f"icp {args.method} {args.mode}"), args.source
    )
    warnings += dropped
    write_tum(args.out, traj)
    if args.save_config:
        write_text(args.save_config, json.dumps(cfg.to_dict(), indent=2) + "\n")
    summary = {
        "source": str(args.source),
        "out": str(args.out),
        "scans": len(res.poses),
        "keyframes": res.n_keyframes,
        "fallbacks": int(res.fallback.sum()),
        "mean_rmse_m": float(res.rmse[~res.fallback][1:].mean()) if (~res.fallback).sum() > 1 else None,
        "duration_s": traj.duration,
        "processing_s": res.elapsed,
        "realtime_factor": res.realtime_factor,
        "path_length_m": traj.path_length,
        "preset": preset,
        "config": cfg.to_dict(),
        "warnings": warnings,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        keyframes = f"{res.n_keyframes} keyframes, " if args.mode == "scan2map" else ""
        print(
            f"{summary['scans']} scans -> {args.out}: {traj.path_length:.2f} m in {traj.duration:.1f} s, "
            f"{keyframes}{summary['fallbacks']} fallbacks to the prior, "
            f"{res.elapsed:.1f} s ({res.realtime_factor:.0f}x real time)"
        )
    return 0
