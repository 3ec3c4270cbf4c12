"""``lego-slam info SOURCE``: what a recording holds (topics, counts, rates, scan layout, cameras, TF)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..io import open_recording
from ._checks import warn_recording

COMMAND = "info"
HELP = "print what a recording (ROS 2/ROS 1 bag, CARMEN or BreezySLAM log) holds"
INPUTS = ("source",)

_FORMATS = {
    "ros2": "ROS 2 bag",
    "ros1": "ROS 1 bag",
    "carmen": "CARMEN log",
    "breezyslam": "BreezySLAM log",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source", metavar="SOURCE", help="bag folder, .mcap, .db3, .bag, .clf/.log[.gz|.bz2] or .dat"
    )


def _rate(count: int, first: float, last: float) -> str:
    if count < 2 or not (math.isfinite(first) and math.isfinite(last)) or last <= first:
        return "-"
    return f"{(count - 1) / (last - first):.2f}"


def describe(rec) -> list[str]:
    """Lines describing a :class:`~lego_slam.io.recording.Recording` (what ``info`` prints)."""
    fmt = _FORMATS.get(rec.format, rec.format)
    if rec.storage:
        fmt += f" ({rec.storage})"
    out = [f"{rec.path.name}: {fmt}"]
    if math.isfinite(rec.start):
        out.append(f"  duration {rec.duration:.3f} s  (start {rec.start:.6f}, end {rec.end:.6f})")
    out.append("  topics:")
    width = max([len(t.name) for t in rec.topics] + [5])
    twidth = max([len(t.msgtype) for t in rec.topics] + [4])
    out.append(f"    {'topic':<{width}}  {'type':<{twidth}}  {'count':>7}  {'rate Hz':>8}")
    for t in rec.topics:
        out.append(
            f"    {t.name:<{width}}  {t.msgtype:<{twidth}}  {t.count:>7}  {_rate(t.count, t.first, t.last):>8}"
        )
    for name, s in rec.scans.items():
        valid = s.valid()
        frac = float(valid.mean()) if valid.size else 0.0
        out.append(
            f"  scans {name}: {len(s)} x {s.n_beams} beams, angles {np.degrees(s.angle_min):.2f}..{np.degrees(s.angle_max):.2f} deg "
            f"(increment {np.degrees(s.angle_increment):.4f} deg = {s.angle_increment:.6f} rad), "
            f"range {s.range_min:g}..{s.range_max:g} m, frame {s.frame_id}, {100 * frac:.1f} % valid beams"
        )
        if s.metadata.get("no_return_value") is not None and s.metadata["no_return_value"] > 0:
            out.append(f"    (readings of {s.metadata['no_return_value']:g} m mean no return and are masked)")
        if s.metadata.get("ignored_edge_beams"):
            out.append(
                f"    ({s.metadata['ignored_edge_beams']} beams at each edge are ignored by the original software)"
            )
    for name, o in rec.odometry.items():
        out.append(f"  odometry {name}: {len(o)} poses, {o.frame_id} -> {o.child_frame_id}")
    for name, j in rec.joint_states.items():
        out.append(
            f"  joint states {name}: {len(j)} x {len(j.names)} ({', '.join(j.names)}), units {j.units}"
        )
    for name, m in rec.imu.items():
        has_q = bool(np.isfinite(m.orientations).all(axis=1).any()) if len(m) else False
        out.append(
            f"  imu {name}: {len(m)} samples, frame {m.frame_id}, orientation {'yes' if has_q else 'no'}"
        )
    for name, c in rec.camera_info.items():
        K = c.K
        out.append(
            f"  camera {name}: {c.width}x{c.height}, fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f}, "
            f"{c.distortion_model} ({len(c.D)} coefficients), frame {c.frame_id}"
        )
    for name, im in rec.images.items():
        kind = "compressed" if im.compressed else "raw"
        out.append(f"  images {name}: {len(im)} {kind} ({im.encoding}), frame {im.frame_id or '-'}")
    frames = rec.tf.frames()
    if frames:
        out.append(f"  tf frames: {', '.join(frames)}")
        for parent, child, static, n in rec.tf.edges():
            out.append(f"    {parent} -> {child}: {'static' if static else f'dynamic, {n} samples'}")
    else:
        out.append("  tf: none")
    gt = rec.ground_truth
    if gt is not None:
        out.append(f"  ground truth: {len(gt)} poses in {gt.frame_id}, {gt.path_length:.2f} m path")
    else:
        out.append("  ground truth: none")
    for w in rec.warnings:
        out.append(f"  note: {w}")
    return out


def run(args: argparse.Namespace) -> int:
    rec = open_recording(args.source)
    warn_recording(COMMAND, rec)
    print("\n".join(describe(rec)))
    return 0
