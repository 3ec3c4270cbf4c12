"""The truth file, README and sanity check written beside simulated calibration images.

Used by :func:`lego_slam.sim.boards.write_calibration_set`; ``truth.yaml`` is a
ROS ``camera_calibration`` file (so ``lego_slam.camera.CameraModel.load`` reads
the true intrinsics from it) extended with the board specs, every simulator
camera parameter, the seed, the true board pose of every view and a plain
OpenCV calibration of the set (``check``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np


def check_calibration_set(folder: Path, boards: dict, params) -> dict:
    """Plain OpenCV calibration of each board's images, against the truth (a sanity check of the set).

    Chessboard: ``findChessboardCorners`` + 11×11 ``cornerSubPix``; ChArUco:
    ``CharucoDetector.detectBoard`` (views with ≥ 6 corners); then ``calibrateCamera``.
    Returns per board: views used, RMS (px), estimated fx, fy, cx, cy and their errors.
    """
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    out = {}
    for name, (board, _) in boards.items():
        obj, img = [], []
        for f in sorted((folder / name).glob("*.jpg")):
            gray = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if name == "chessboard":
                ok, c = cv2.findChessboardCorners(gray, board.grid)
                if ok:
                    obj.append(board.object_points().astype(np.float32))
                    img.append(cv2.cornerSubPix(gray, c, (11, 11), (-1, -1), crit))
            else:
                cc, ids, _, _ = cv2.aruco.CharucoDetector(board.board()).detectBoard(gray)
                if ids is not None and len(ids) >= 6:
                    obj.append(board.object_points()[ids.ravel()].astype(np.float32))
                    img.append(cc.astype(np.float32))
        if len(img) < 3:
            out[name] = {"views_used": len(img)}
            continue
        rms, K, _, _, _ = cv2.calibrateCamera(obj, img, (params.width, params.height), None, None)
        est = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
        out[name] = {
            "views_used": len(img),
            "rms_px": round(float(rms), 4),
            "fx_fy_cx_cy": [round(float(v), 3) for v in est],
            "fx_fy_error_percent": [
                round(float(100 * (est[i] / t - 1)), 3) for i, t in ((0, params.fx), (1, params.fy))
            ],
            "cx_cy_error_px": [round(float(est[2] - params.cx), 3), round(float(est[3] - params.cy), 3)],
        }
    return out


_README = """# Calibration images of the simulated RealSense D435 colour camera

Synthetic board photos for day 5 (camera calibration), made by the kit's camera
simulator, with the true intrinsics beside them so a calibration can be scored.
This file is written by the generator together with the images.

| folder / file | what |
|---|---|
| `chessboard/chessboard_00.jpg` … | {n_chess} views of a {chess_cols} × {chess_rows} inner-corner chessboard, {chess_mm:g} mm squares (OpenCV's sample board); board spec `{chess_spec}` |
| `charuco/charuco_00.jpg` … | {n_charuco} views of a ChArUco board, {ch_sx} × {ch_sy} squares of {ch_sq_mm:g} mm with {ch_m_mm:g} mm `{ch_dict}` markers, current (non-legacy) `cv2.aruco.CharucoBoard` layout; spec `{charuco_spec}` |
| `truth.yaml` | the true camera as a ROS `camera_calibration` file (`image_width`, `image_height`, `camera_matrix`, `distortion_model: plumb_bob`, `distortion_coefficients`, …; loads with `lego_slam.camera.CameraModel.load`), plus `boards` (specs), `camera` (every simulator parameter), `seed`, `check` (the sanity calibration below) and `views`: for each image its board, the distance to the board centre (m), the tilt (°) and the true `T_camera_board` (4 × 4, board in `camera_color_optical_frame`) |

Images: {width} × {height} colour JPEG (quality {quality}).

## How they were made

The board is "held by hand" in front of the camera (chessboard {chess_d0:g}–{chess_d1:g} m,
ChArUco {ch_d0:g}–{ch_d1:g} m from the board centre), tilted 5–40° (every other view more
than 22°), turned in its plane by up to 20° (the ChArUco board also sideways), with its
centre visiting the image centre, edges and corners in turn so the corners cover the
whole image.  Each pose keeps every square at least {chess_px:g} px (chessboard) or
{ch_px:g} px (ChArUco) wide, so OpenCV's usual 11 × 11 `cornerSubPix` window sees a single
corner and the markers stay readable; the chessboard is always wholly in view, the
ChArUco board may be partly outside (≥ {ch_in:.0%} of its corners inside).

Rendering (`lego_slam.sim.boards.render_board`): the printed sheet (pattern plus one
square of white margin) is a texture warped into an ideal pinhole image at 3×
resolution, bent by the true plumb_bob lens distortion (an exact inverse remap), box-
filtered to {width} × {height}, then blurred (defocus σ 0.35–0.8 px, hand shake up to
1.2 px), given an exposure of 0.75–1.15, vignetting, photon and read noise and gamma,
in front of out-of-focus clutter.  Rendered corners land within about 0.05 px (mean)
of `cv2.projectPoints` of the true corners.

Board frame: x along the columns, y along the rows (down the printed board), z into
the board, metres; origin at the first inner corner (chessboard) or the outer top-left
corner of the squares (ChArUco, OpenCV's convention).

## The truth, and a sanity check

fx = {fx:g}, fy = {fy:g}, cx = {cx:g}, cy = {cy:g} px;
D = (k1, k2, p1, p2, k3) = {D}.

Plain `cv2.calibrateCamera` on these images (chessboard: `findChessboardCorners` +
11 × 11 `cornerSubPix`; ChArUco: `CharucoDetector.detectBoard`), run by the generator:

| board | views used | RMS (px) | fx, fy error (%) | cx, cy error (px) |
|---|---|---|---|---|
{check_rows}

## Regenerate (deterministic: same seed, same bytes)

```
python -m lego_slam.sim.boards --out data/calibration --seed {seed}
```

or `lego-slam simulate --scenario calibration --out data/calibration`; both call
`lego_slam.sim.boards.write_calibration_set(out_dir, params, rng, n_chessboard, n_charuco)`,
which replaces the folder as a whole.
"""


def readme_text(truth: dict, boards: dict, quality: int) -> str:
    """``README.md`` of a calibration set from its ``truth.yaml`` contents."""
    b = truth["boards"]
    ch, cu = b["chessboard"], b["charuco"]
    cam = truth["camera"]
    rows = []
    for name, c in truth["check"].items():
        if "rms_px" in c:
            fe, ce = c["fx_fy_error_percent"], c["cx_cy_error_px"]
            rows.append(
                f"| {name} | {c['views_used']} | {c['rms_px']:.3f} | {fe[0]:+.3f}, {fe[1]:+.3f} | {ce[0]:+.2f}, {ce[1]:+.2f} |"
            )
        else:
            rows.append(f"| {name} | {c['views_used']} | - | - | - |")
    chess, charuco = boards["chessboard"][0], boards["charuco"][0]
    return _README.format(
        n_chess=ch["views"], chess_cols=ch["cols"], chess_rows=ch["rows"], chess_mm=ch["square"] * 1000,
        chess_spec=ch["spec"], n_charuco=cu["views"], ch_sx=cu["squares_x"], ch_sy=cu["squares_y"],
        ch_sq_mm=cu["square"] * 1000, ch_m_mm=cu["marker"] * 1000, ch_dict=cu["dictionary"], charuco_spec=cu["spec"],
        width=truth["image_width"], height=truth["image_height"], quality=quality,
        chess_d0=chess.distances[0], chess_d1=chess.distances[1], ch_d0=charuco.distances[0], ch_d1=charuco.distances[1],
        chess_px=chess.min_square_px, ch_px=charuco.min_square_px, ch_in=charuco.min_inside,
        fx=cam["fx"], fy=cam["fy"], cx=cam["cx"], cy=cam["cy"], D=tuple(cam["distortion"]),
        check_rows="\n".join(rows), seed=truth["seed"] if truth["seed"] is not None else "N",
    )  # fmt: skip


_POSE_KEYS = ("distances", "min_square_px", "min_inside", "quarter_turns")


def calibration_truth_dict(params, boards: dict, views: list) -> dict:
    """``truth.yaml`` contents: a ROS ``camera_calibration`` file plus board specs, camera and views."""

    def mat(a, rows, cols):
        return {"rows": rows, "cols": cols, "data": [float(x) for x in np.ravel(a)]}

    P = np.hstack([params.K, np.zeros((3, 1))])
    return {
        "image_width": params.width,
        "image_height": params.height,
        "camera_name": "d435_color_simulated",
        "camera_matrix": mat(params.K, 3, 3),
        "distortion_model": "plumb_bob",
        "distortion_coefficients": mat(params.D, 1, 5),
        "rectification_matrix": mat(np.eye(3), 3, 3),
        "projection_matrix": mat(P, 3, 4),
        "generator": "lego_slam.sim.boards.write_calibration_set",
        "boards": {
            name: {
                "spec": b.spec,
                "views": n,
                **{k: v for k, v in dataclasses.asdict(b).items() if k not in _POSE_KEYS},
                "frame": "x along columns, y along rows, z into the board; metres",
            }
            for name, (b, n) in boards.items()
        },  # fmt: skip
        "camera": params.to_dict(),
        "views": views,
    }
