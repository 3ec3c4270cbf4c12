"""Exercises of notebook 09 (ArUco markers): the report's Listing 2, corner order and units, frames, the tilt.

:func:`report_listing2` is the report's Listing 2 as it was written, for the
ArUco API of OpenCV 4.6 and older; the notebook shows it and runs it to see
why it fails today.  The kit's replacement is
:meth:`lego_slam.aruco.MarkerDetector.detect` with
:func:`lego_slam.aruco.estimate_pose`.
"""

from __future__ import annotations

import numpy as np

from ..core.geometry import invert_transform, make_transform
from .exercise import Exercise, letter, letter_hint

#: side of the room's markers, metres (the world file's 12 cm markers)
MARKER_SIZE = 0.12


# --------------------------------------------------------------------------- the report's Listing 2
def report_listing2(frame, camera_matrix, dist_coeffs, marker_size, dictionary):
    """The report's Listing 2: one frame → ``detected``, id → ``T_cam_m`` (4, 4), for ``updateMap``.

    Written against the ArUco API of OpenCV 4.6 and older, where
    ``cv2.aruco.detectMarkers`` was a free function and
    ``cv2.aruco.estimatePoseSingleMarkers`` returned one ``rvec, tvec`` per
    marker.  OpenCV 4.7 moved detection into :class:`cv2.aruco.ArucoDetector`
    and removed ``estimatePoseSingleMarkers``: on OpenCV 4.7 and later
    (and 5.x) this raises :class:`AttributeError`.

    Parameters
    ----------
    frame : (H, W, 3) uint8, BGR
    camera_matrix : (3, 3) float, pixels
    dist_coeffs : (5,) float
    marker_size : float, metres
    dictionary : cv2.aruco.Dictionary
    """
    import cv2  # cv2: slow to import

    gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    corners_list, ids, _ = cv2.aruco.detectMarkers(
        gray, dictionary, cameraMatrix=camera_matrix, distCoeff=dist_coeffs
    )
    rvecs, tvecs, _ = cv2.aruco.estimatePoseSingleMarkers(
        corners_list, marker_size, camera_matrix, dist_coeffs
    )
    detected = {}
    for i in range(len(ids)):
        marker_id = int(ids[i][0])
        R, _ = cv2.Rodrigues(rvecs[i])
        T_cam_m = np.eye(4)
        T_cam_m[0:3, 0:3] = R
        T_cam_m[0:3, 3] = tvecs[i].ravel()
        detected[marker_id] = T_cam_m
    return detected


# --------------------------------------------------------------------------- 08.1 the marker's object points
def solution_object_points():
    h = MARKER_SIZE / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def check_object_points(answer):
    from ..aruco import marker_object_points  # cv2: slow to import

    want = marker_object_points(MARKER_SIZE)
    got = np.asarray(answer, dtype=float)
    if got.shape == (4, 2):
        return False, "solvePnP needs 3-D points: give each corner its z too — (4, 3), one row per corner."
    if got.shape != (4, 3):
        return False, f"give one row (x, y, z) per corner: shape (4, 3); yours has shape {got.shape}."
    if not np.allclose(got[:, 2], 0.0):
        return (
            False,
            "the four corners lie in the marker's own plane: which coordinate is then the same for all?",
        )
    side = float(np.mean(np.linalg.norm(got - np.roll(got, 1, axis=0), axis=1)))
    if not np.isclose(side, MARKER_SIZE, rtol=1e-6):
        return False, (
            f"your square's side is {side:g}: solvePnP returns tvec in the unit of the object points, "
            "and every distance of the kit is in metres."
        )
    if not np.allclose(got.mean(axis=0), 0.0, atol=1e-12):
        return (
            False,
            "the marker frame's origin is the marker's centre: the mean of the four corners must be 0.",
        )
    if not np.allclose(got, want, atol=1e-9):
        return False, (
            "right size, wrong order: row k must be the corner the detector returns k-th "
            "(top-left, top-right, bottom-right, bottom-left as printed), with the marker's x to the right "
            "and y up — look at where the buggy port put its first corner."
        )
    return True, "the corners in the detector's order, in metres: the pose is the kit's."


def _wrong_object_points_cm():
    h = 12 / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def _wrong_object_points_order():
    h = MARKER_SIZE / 2
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


def _wrong_object_points_2d():
    h = MARKER_SIZE / 2
    return np.array([[-h, h], [h, h], [h, -h], [-h, -h]])


# --------------------------------------------------------------------------- 08.2 a marker in base_link
def _random_pose(rng: np.random.Generator, reach: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation  # scipy: slow to import

    R = Rotation.from_rotvec(rng.uniform(-np.pi, np.pi, 3) / np.sqrt(3)).as_matrix()
    return make_transform(R, rng.uniform(-reach, reach, 3))


def solution_marker_in_base(T_base_opt, T_opt_m):
    return T_base_opt @ T_opt_m


def check_marker_in_base(fn):
    from ..aruco import MarkerPose, poses_in_frame  # cv2: slow to import

    rng = np.random.default_rng(8)
    for k in range(20):
        T_base_opt = _random_pose(rng, 0.3)
        T_opt_m = _random_pose(rng, 3.0)
        pose = MarkerPose(k, MARKER_SIZE, T_opt_m, 0.1, False, 0.0, T_opt_m, 0.2)
        want = poses_in_frame([pose], T_base_opt)[k]
        got = np.asarray(fn(T_base_opt.copy(), T_opt_m.copy()), dtype=float)
        if got.shape != (4, 4):
            return False, f"return the 4×4 matrix T_base_m; yours has shape {got.shape}."
        if np.allclose(got, T_opt_m @ T_base_opt, atol=1e-9):
            return False, (
                "the two matrices are multiplied the wrong way round: read each T_a_b as 'from b to a' "
                "and chain the subscripts so that the inner ones meet."
            )
        if np.allclose(got, invert_transform(T_base_opt) @ T_opt_m, atol=1e-9):
            return False, (
                "T_base_opt already maps optical-frame points into base_link: which inverse is there to take?"
            )
        if not np.allclose(got, want, atol=1e-9):
            return False, (
                "not the marker in base_link yet: a point p_m of the marker is p_opt = T_opt_m p_m in the "
                "camera; where is that point in base_link?"
            )
    return True, "T_base_m = T_base_opt · T_opt_m: the subscripts chain base ← optical ← marker."


def _wrong_marker_in_base_swapped(T_base_opt, T_opt_m):
    return T_opt_m @ T_base_opt


def _wrong_marker_in_base_inverted(T_base_opt, T_opt_m):
    return np.linalg.inv(T_base_opt) @ T_opt_m


# --------------------------------------------------------------------------- 08.3 the tilt at twice the distance
#: the choices of 08.3 and the factor each stands for
TILT_CHOICES = {"A": 0.5, "B": 1.0, "C": 2.0, "D": 4.0}


def tilt_growth() -> float:
    """How much the face-on tilt floor grows from 1 m to 2 m (the room's markers, the D435's focal length)."""
    from ..aruco.accuracy import tilt_floor  # cv2: slow to import

    near = tilt_floor(0.025, MARKER_SIZE, 611.6, 1.0)
    return tilt_floor(0.025, MARKER_SIZE, 611.6, 2.0) / near


def check_tilt_doubling(answer):
    choice = letter(answer, TILT_CHOICES)
    if choice is None:
        return False, letter_hint(TILT_CHOICES, answer)
    growth = tilt_growth()
    truth = min(TILT_CHOICES, key=lambda c: abs(np.log(TILT_CHOICES[c] / growth)))
    if choice == truth:
        return True, "the floor grows with the square of the distance: σ_θ = 2 σ Z² / (f s²)."
    if TILT_CHOICES[choice] < 1.0:
        return (
            False,
            "a marker twice as far looks half as big: does that make its tilt easier or harder to see?",
        )
    if TILT_CHOICES[choice] == 1.0:
        return (
            False,
            "the corner noise stays the same in pixels, but the marker's image does not: think again.",
        )
    return False, (
        "half of the story: the marker's image is half as wide at twice the distance — and a tilt moves its "
        "corners only through perspective (the near edge grows, the far edge shrinks): how does that "
        "depend on the distance?"
    )


EXERCISES = [
    Exercise(
        "09.1",
        "two bugs in a port of Listing 2",
        "find the bug",
        check_object_points,
        solution_object_points(),
        (_wrong_object_points_cm(), _wrong_object_points_order(), _wrong_object_points_2d()),
    ),
    Exercise(
        "09.2",
        "a marker in base_link",
        "implement",
        check_marker_in_base,
        solution_marker_in_base,
        (_wrong_marker_in_base_swapped, _wrong_marker_in_base_inverted),
    ),
    Exercise(
        "09.3",
        "the tilt of a marker twice as far",
        "predict",
        check_tilt_doubling,
        "D",
        ("C", "B", "A"),
    ),
]
