"""``lego-slam calibrate``: camera intrinsics from chessboard or ChArUco images → ROS calibration YAML."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.atomic import atomic_path, check_target
from ._checks import at_least, non_negative, non_negative_float, positive_int

COMMAND = "calibrate"
HELP = "calibrate a camera from chessboard/ChArUco images and write the ROS camera_calibration YAML"
INPUTS = ("images",)
OUTPUTS = ("out", "coverage")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "images", nargs="+", metavar="IMAGES_OR_DIR", help="image files and/or folders of images"
    )
    parser.add_argument(
        "--board",
        required=True,
        help="board spec: chessboard:COLSxROWS:SQUARE (inner corners, metres) or "
        "charuco:SQUARES_XxSQUARES_Y:SQUARE:MARKER:DICTIONARY, e.g. chessboard:9x6:0.025",
    )
    parser.add_argument("--out", required=True, help="output YAML (what camera_info_manager reads)")
    parser.add_argument("--camera-name", default="camera", help="camera_name written to the file")
    parser.add_argument(
        "--flags",
        default="",
        help="calibrateCamera flags, comma separated (e.g. FIX_ASPECT_RATIO,ZERO_TANGENT_DIST)",
    )
    parser.add_argument(
        "--reject-factor",
        type=non_negative_float,
        default=3.0,
        help="drop views whose RMS error exceeds this many times the median and re-solve (0: keep all)",
    )
    parser.add_argument(
        "--min-views", type=positive_int, default=3, help="fewest usable views accepted (default 3)"
    )
    parser.add_argument("--coverage", metavar="PNG", help="also save a plot of where the corners fell")


def run(args: argparse.Namespace) -> int:
    from ..calibration import calibrate  # cv2: slow to import

    for path in (args.out, args.coverage):
        if path:
            check_target(path)
    at_least("--min-views", args.min_views, 1)
    non_negative("--reject-factor", args.reject_factor)
    result = calibrate(
        args.images,
        args.board,
        flags=args.flags,
        reject_factor=args.reject_factor if args.reject_factor > 0 else None,
        min_views=args.min_views,
        camera_name=args.camera_name,
    )
    path = result.camera.save(args.out)
    print(result.summary())
    if not args.quiet:
        print(f"wrote {path}")
    if args.coverage:
        import matplotlib  # matplotlib: slow to import

        matplotlib.use("Agg")

        from ..viz.camera import plot_coverage  # cv2: slow to import

        fig = plot_coverage(result.views, result.camera.size, outliers=result.outlier_views)
        with atomic_path(args.coverage) as tmp:
            fig.savefig(tmp, dpi=120, format=Path(args.coverage).suffix.lstrip(".") or "png")
        if not args.quiet:
            print(f"wrote {args.coverage}")
    return 0
