"""``lego-slam evaluate``: ATE, RPE and drift against a reference, or the Kümmerle relations metric."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..core.atomic import atomic_path, check_target
from ..core.errors import TrajectoryError
from ..core.trajectory import read_tum
from ..evaluation import (
    AssociationConfig,
    associate,
    ate,
    compare,
    drift,
    read_relations,
    relations_error,
    rpe,
)
from ..evaluation.rpe import pair_indices, pair_span
from ..io import open_recording
from ..viz.trajectories import plot_trajectories
from ._checks import positive, positive_float, positive_float_or_inf, read_input, warn_recording

COMMAND = "evaluate"
HELP = "score trajectories (TUM) against ground truth (ATE/RPE/drift) or a relations file"
INPUTS = ("estimates", "gt", "relations")
OUTPUTS = ("plot",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("estimates", nargs="+", metavar="ESTIMATE", help="estimated trajectories (TUM files)")
    parser.add_argument("--gt", help="reference: a TUM file, or a recording with /ground_truth")
    parser.add_argument("--relations", help="relations file (t1 t2 x y z roll pitch yaw per line)")
    parser.add_argument(
        "--align",
        choices=("se3", "sim3", "se2", "first", "none"),
        default="se3",
        help="ATE alignment: rigid 3-D, with scale, planar, first pose on first pose, or none (default se3)",
    )
    parser.add_argument(
        "--delta", type=positive_float, default=1.0, help="RPE delta in --delta-unit (default 1)"
    )
    parser.add_argument(
        "--delta-unit",
        choices=("m", "s", "frames"),
        default="m",
        help="RPE delta measured as travelled distance, time or poses along the reference (default m)",
    )
    parser.add_argument("--all-pairs", action="store_true", help="RPE over all pairs, not consecutive ones")
    parser.add_argument(
        "--method",
        choices=("interpolate", "nearest"),
        default="interpolate",
        help="time association: interpolate the reference at each estimate stamp, or take the nearest "
        "pose within --max-dt (default interpolate)",
    )
    parser.add_argument(
        "--max-dt", type=positive_float_or_inf, default=0.02, help="nearest-neighbour tolerance, s"
    )
    parser.add_argument("--plot", help="save a top-view plot of the aligned trajectories (PNG/PDF/SVG)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")


def _reference(path: str):
    p = Path(path)
    if p.is_file() and p.suffix in (".tum", ".txt", ".csv"):
        return read_input(read_tum, p, "a TUM trajectory")
    rec = open_recording(p)
    warn_recording(COMMAND, rec)
    if rec.ground_truth is None:
        raise TrajectoryError(f"{p}: recording holds no ground truth (/ground_truth)")
    return rec.ground_truth.with_name(f"{p.name} ground truth")


def _rpe_skipped(est, ref, args: argparse.Namespace, assoc: AssociationConfig) -> str | None:
    """Why RPE is skipped for ``est`` (the reference is shorter than ``--delta``), or None."""
    base = associate(est, ref, assoc).ref
    modes = {args.all_pairs, False}  # compare() (the table) uses consecutive pairs
    if all(len(pair_indices(base, args.delta, args.delta_unit, all_pairs=m)) for m in modes):
        return None
    span = pair_span(base, args.delta_unit)
    hint = "a smaller --delta" + (" or --delta-unit frames" if args.delta_unit != "frames" else "")
    return (
        f"RPE skipped: the reference spans {span:.3g} {args.delta_unit} where it overlaps the estimate, "
        f"less than --delta {args.delta:g} {args.delta_unit}; give {hint}"
    )


def run(args: argparse.Namespace) -> int:
    if not args.gt and not args.relations:
        raise TrajectoryError("give --gt REFERENCE and/or --relations FILE")
    if args.plot:
        check_target(args.plot)
    positive("--delta", args.delta, allow_inf=False)
    if args.delta_unit == "frames" and args.delta != int(args.delta):
        raise TrajectoryError(f"--delta must be a whole number with --delta-unit frames, got {args.delta:g}")
    positive("--max-dt", args.max_dt)
    ests = [read_input(read_tum, p, "a TUM trajectory") for p in args.estimates]
    names = [e.name for e in ests]
    if len(set(names)) != len(names):
        ests = [e.with_name(str(p)) for e, p in zip(ests, args.estimates)]
    ref = _reference(args.gt) if args.gt else None
    rel = read_input(read_relations, args.relations, "a relations file") if args.relations else None
    assoc = AssociationConfig(method=args.method, max_dt=args.max_dt)
    out: dict = {"estimates": []}
    rpe_ok = True
    for est in ests:
        entry: dict = {"name": est.name}
        if ref is not None:
            entry["ate"] = ate(est, ref, align=args.align, association=assoc).to_dict()
            skipped = _rpe_skipped(est, ref, args, assoc)
            if skipped is None:
                entry["rpe"] = rpe(
                    est,
                    ref,
                    delta=args.delta,
                    unit=args.delta_unit,
                    all_pairs=args.all_pairs,
                    association=assoc,
                ).to_dict()
            else:
                entry["rpe"], entry["rpe_skipped"] = None, skipped
                rpe_ok = False
            entry["drift"] = drift(est, ref, association=assoc).to_dict()
        if rel is not None:
            entry["relations"] = relations_error(est, rel).to_dict()
        out["estimates"].append(entry)
    table = compare(
        ests, ref, relations=rel, align=args.align, rpe_delta=args.delta if ref is not None and rpe_ok else None,
        rpe_unit=args.delta_unit, method=args.method, max_dt=args.max_dt,
    )  # fmt: skip
    out["table"] = table.to_dict()
    if args.plot:
        if ref is None:
            raise TrajectoryError("--plot needs --gt")
        fig = plot_trajectories(ests, ref, align=args.align, title=f"aligned ({args.align})")
        with atomic_path(args.plot) as tmp:
            fig.savefig(tmp, dpi=120)
        out["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(out, indent=2, default=float))
        return 0
    for e in out["estimates"]:
        print(e["name"])
        if "ate" in e:
            a, r, d = e["ate"], e["rpe"], e["drift"]
            print(
                f"  ATE ({args.align}): rmse {a['translation_m']['rmse']:.4f} m, mean {a['translation_m']['mean']:.4f} m, "
                f"max {a['translation_m']['max']:.4f} m, rotation rmse {a['rotation_deg']['rmse']:.3f} deg "
                f"({a['settings']['n_pairs']} pairs)"
            )
            if r is None:
                print(f"  {e['rpe_skipped']}")
            else:
                print(
                    f"  RPE (delta {args.delta:g} {args.delta_unit}): translation rmse "
                    f"{r['translation_m']['rmse']:.4f} m, rotation rmse {r['rotation_deg']['rmse']:.3f} deg "
                    f"({r['settings']['n_pairs']} pairs)"
                )
            print(
                f"  drift: {d['final_error']:.4f} m after {d['path_length']:.2f} m = {d['drift_percent']:.2f} %, "
                f"final heading error {d['final_heading_error_deg']:+.3f} deg"
            )
        if "relations" in e:
            x = e["relations"]
            print(
                f"  relations ({x['n']}): translation {x['trans_mean']:.4f} ± {x['trans_std']:.4f} m, "
                f"rotation {x['rot_mean_deg']:.3f} ± {x['rot_std_deg']:.3f} deg"
            )
    if len(ests) > 1:
        print()
        print(table.to_text())
    return 0
