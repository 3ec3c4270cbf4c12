"""Exercises of notebook 08 (camera calibration): a view's reprojection error, face-on views, a board in millimetres.

The checkers compute with the kit: the per-view reprojection errors of the
kit's solver (``cv2.calibrateCameraExtended`` behind
:func:`lego_slam.calibration.calibrate`) on board views simulated with the true
camera of ``data/calibration/truth.yaml``, and :func:`~lego_slam.calibration.calibrate`
on the bundled chessboard images.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import yaml

from ..core import data
from ..core.geometry import make_transform
from .exercise import Exercise, letter, letter_hint

#: the board of the bundled chessboard images
BOARD = "chessboard:9x6:0.025"


def _truth() -> tuple[object, list[dict]]:
    """The true camera and the views of ``truth.yaml`` (file, board, tilt_deg, T_camera_board)."""
    from ..camera import CameraModel  # cv2: slow to import

    path = data.path("calibration/truth.yaml")
    return CameraModel.load(path), yaml.safe_load(path.read_text())["views"]


def _chessboard_files() -> list:
    from ..calibration import image_files  # cv2: slow to import

    return image_files(data.path("calibration/chessboard"))


# --------------------------------------------------------------------------- 07.1 reprojection error
@lru_cache(maxsize=1)
def _simulated_calibration():
    """Chessboard views simulated with the true camera (0.2 px corner noise) and the kit's solution.

    Returns
    -------
    camera : CameraModel
        The calibrated camera.
    poses : list of (4, 4) float
        ``T_cam_board`` of each view, as the solver found it.
    views : list of BoardView
    errors : (V,) float
        The solver's RMS reprojection error of each view, pixels.
    """
    import cv2  # slow to import

    from ..calibration.boards import BoardView, ChessboardSpec  # cv2: slow to import
    from ..calibration.solve import _solve  # cv2: slow to import
    from ..camera import CameraModel  # cv2: slow to import

    truth, meta = _truth()
    board = ChessboardSpec(9, 6, 0.025).object_points()
    rng = np.random.default_rng(71)
    views = []
    for v in meta:
        if v["board"] != "chessboard":
            continue
        T = np.array(v["T_camera_board"], dtype=float)
        corners = truth.project(board @ T[:3, :3].T + T[:3, 3]) + rng.normal(0.0, 0.2, (len(board), 2))
        views.append(BoardView(v["file"], truth.size, corners.astype(np.float32), board))
    _, K, D, rvecs, tvecs, _, errors = _solve(views, 0)
    camera = CameraModel(K, D, truth.width, truth.height)
    poses = [make_transform(cv2.Rodrigues(r)[0], np.ravel(t)) for r, t in zip(rvecs, tvecs)]
    return camera, poses, views, errors


def solution_reprojection_error(camera, T_cam_board, board_points, corners):
    X = board_points @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]  # board frame → camera frame
    d = camera.project(X) - corners
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def check_reprojection_error(fn):
    from ..camera import CameraModel  # cv2: slow to import

    camera, poses, views, errors = _simulated_calibration()
    for k, (T, view, want) in enumerate(zip(poses, views, errors)):
        P = view.object_points.astype(float)
        c = view.image_points.astype(float)
        got = float(np.asarray(fn(camera, T.copy(), P.copy(), c.copy()), dtype=float).reshape(()))
        if np.isclose(got, want, rtol=1e-7, atol=1e-9):
            continue
        d = camera.project(P @ T[:3, :3].T + T[:3, 3]) - c
        dist = np.linalg.norm(d, axis=1)
        no_lens = CameraModel(camera.K, np.zeros_like(camera.D), camera.width, camera.height)
        d0 = no_lens.project(P @ T[:3, :3].T + T[:3, 3]) - c
        if np.isclose(got, dist.mean(), rtol=1e-7):
            return (
                False,
                f"view {k}: that is the mean distance; the calibration reports the root of the mean *squared* distance.",
            )
        if np.isclose(got, np.sqrt(np.mean(d * d)), rtol=1e-7):
            return (
                False,
                f"view {k}: you average over the x and y coordinates separately: average over the corners.",
            )
        if np.isclose(got, np.sqrt(np.mean(np.sum(d0 * d0, axis=1))), rtol=1e-7):
            return (
                False,
                f"view {k}: {got:.2f} px instead of about {want:.2f} px: the projection leaves out the lens distortion D.",
            )
        if got > 20 * want:
            return False, (
                f"view {k}: {got:.3g} px — the projected corners land far from the detected ones: do the board "
                "points reach the camera frame (T_cam_board maps board → camera)?"
            )
        return False, f"view {k}: {got:.4f} px, the calibration says {want:.4f} px."
    return True, "your number is the per-view error calibrate reports, to the last digits."


def _wrong_reprojection_mean(camera, T_cam_board, board_points, corners):
    X = board_points @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]
    return float(np.mean(np.linalg.norm(camera.project(X) - corners, axis=1)))


def _wrong_reprojection_no_distortion(camera, T_cam_board, board_points, corners):
    X = board_points @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]
    uv = X[:, :2] / X[:, 2:] @ camera.K[:2, :2].T + camera.K[:2, 2]
    return float(np.sqrt(np.mean(np.sum((uv - corners) ** 2, axis=1))))


def _wrong_reprojection_inverse_pose(camera, T_cam_board, board_points, corners):
    T = np.linalg.inv(T_cam_board)
    X = board_points @ T[:3, :3].T + T[:3, 3]
    X[:, 2] = np.abs(X[:, 2]) + 1e-3
    return float(np.sqrt(np.mean(np.sum((camera.project(X) - corners) ** 2, axis=1))))


# --------------------------------------------------------------------------- 07.2 only face-on views
#: views whose board is tilted less than this from face-on (degrees) count as face-on
FACE_ON_DEG = 12.0


def face_on_files() -> list:
    """The bundled chessboard images whose board is tilted less than ``FACE_ON_DEG`` (from truth.yaml)."""
    _, meta = _truth()
    tilt = {v["file"].split("/")[-1]: v["tilt_deg"] for v in meta if v["board"] == "chessboard"}
    return [f for f in _chessboard_files() if tilt[f.name] < FACE_ON_DEG]


@lru_cache(maxsize=1)
def face_on_outcome() -> dict[str, tuple[float, float]]:
    """``{"all": (rms px, fx error %), "face-on": (...)}``: all 15 chessboard views against the face-on ones."""
    from ..calibration import calibrate  # cv2: slow to import

    truth, _ = _truth()
    out = {}
    for name, files in (("all", _chessboard_files()), ("face-on", face_on_files())):
        res = calibrate(files, BOARD)
        out[name] = (res.rms, 100.0 * (res.camera.fx / truth.fx - 1.0))
    return out


_FACE_CHOICES = {
    "A": ("rises", "further"),
    "B": ("stays", "further"),
    "C": ("stays", "as close"),
    "D": ("rises", "as close"),
}


def check_face_on(answer):
    choice = letter(answer, _FACE_CHOICES)
    if choice is None:
        return False, letter_hint(_FACE_CHOICES, answer)
    (rms_all, fx_all), (rms_face, fx_face) = face_on_outcome()["all"], face_on_outcome()["face-on"]
    rms_true = "rises" if rms_face >= 1.5 * rms_all else "stays"
    fx_true = "further" if abs(fx_face) >= 3 * abs(fx_all) else "as close"
    rms_said, fx_said = _FACE_CHOICES[choice]
    if rms_said != rms_true:
        return False, (
            "think about the RMS first: three views have fewer corners to fit with the same number of "
            "camera parameters. Is that harder or easier to fit?"
        )
    if fx_said != fx_true:
        return False, (
            "the RMS part is right. Now fx: a board seen face-on that is twice as far away and seen with twice "
            "the focal length gives the same picture. What tells the two apart?"
        )
    return True, (
        "a small RMS says the model fits the corners it was given, not that the camera is known: "
        "views tilted in different directions are what pin down the focal length."
    )


# --------------------------------------------------------------------------- 07.3 a board in millimetres
#: the board spec of the buggy calibration in the notebook, and the images it used
BUGGY_BOARD = "chessboard:9x6:25"
N_IMAGES = 5


def _distance_ratio(result, meta) -> float:
    """Median of (distance to the board's centre, calibrated) / (the same, true) over the used views."""
    from ..calibration.boards import ChessboardSpec  # cv2: slow to import

    true_T = {v["file"].split("/")[-1]: np.array(v["T_camera_board"], dtype=float) for v in meta}
    true_centre = ChessboardSpec(9, 6, 0.025).object_points().astype(float).mean(axis=0)
    ratios = []
    for view, T in zip(result.views, result.extrinsics):
        centre = T[:3, :3] @ view.object_points.astype(float).mean(axis=0) + T[:3, 3]
        Tt = true_T[view.name]
        ratios.append(np.linalg.norm(centre) / np.linalg.norm(Tt[:3, :3] @ true_centre + Tt[:3, 3]))
    return float(np.median(ratios))


def check_board_spec(answer):
    from ..calibration import calibrate  # cv2: slow to import

    if not isinstance(answer, str):
        return False, 'write the board as a string, like the notebook does: "chessboard:COLSxROWS:SQUARE".'
    truth, meta = _truth()
    result = calibrate(_chessboard_files()[:N_IMAGES], answer)
    ratio = _distance_ratio(result, meta)
    fx_error = result.camera.fx / truth.fx - 1.0
    if abs(ratio - 1.0) < 0.01 and abs(fx_error) < 0.005:
        return True, "the board poses now come out at the true distances; K did not change at all."
    if abs(ratio - 1.0) >= 0.01:
        power = np.log10(ratio)
        if abs(power - round(power)) < 0.01:  # 10, 100, 1000 times: a unit
            return False, (
                f"with this spec every board comes out {ratio:.4g} times as far away as it really is. "
                "In which unit does the kit expect the side of a square?"
            )
        return False, (
            f"with this spec every board comes out {ratio:.4g} times as far away as it really is: "
            "the distances scale with the side of a square you give. How big are the squares?"
        )
    return (
        False,
        f"the distances are right now, but fx is {100 * fx_error:+.2f} % off the truth: check the corner counts.",
    )


EXERCISES = [
    Exercise(
        "08.1",
        "a view's reprojection error",
        "implement",
        check_reprojection_error,
        solution_reprojection_error,
        (_wrong_reprojection_mean, _wrong_reprojection_no_distortion, _wrong_reprojection_inverse_pose),
    ),
    Exercise(
        "08.2",
        "calibrating from face-on views only",
        "predict",
        check_face_on,
        "B",
        ("A", "C", "D"),
    ),
    Exercise(
        "08.3",
        "a board in the wrong unit",
        "find the bug",
        check_board_spec,
        BOARD,
        (BUGGY_BOARD, "chessboard:9x6:2.5"),
    ),
]
