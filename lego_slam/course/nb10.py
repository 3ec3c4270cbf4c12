"""Exercises of notebook 10 (marker SLAM): placing a marker, where the report's map drifts, a better camera.

The checkers of 10.2 and 10.3 run the report's ``updateMap``
(:func:`lego_slam.marker_slam.update_map`) over every marker sighting of the
bundled ``room_spin`` recording, as the notebook does; the sightings are
computed once per session (:func:`room_spin`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..core import data
from ..core.geometry import invert_transform, make_transform
from ..io import open_recording
from ..sim.world import load_world
from .exercise import Exercise, letter, letter_hint


@lru_cache(maxsize=1)
def room_spin():
    """Every marker sighting of ``bags/room_spin`` and the true layout: ``(Observations, MarkerMap)``."""
    from ..marker_slam import observe_recording, true_map  # cv2, scipy: slow to import

    truth = true_map(load_world(data.path("worlds/room.yaml")))
    obs = observe_recording(open_recording(data.path("bags/room_spin")), truth.size, truth.dictionary)
    return obs, truth


# --------------------------------------------------------------------------- 10.1 placing a new marker
def _random_pose(rng: np.random.Generator, reach: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation  # scipy: slow to import

    R = Rotation.from_rotvec(rng.uniform(-np.pi, np.pi, 3) / np.sqrt(3)).as_matrix()
    return make_transform(R, rng.uniform(-reach, reach, 3))


def solution_place_marker(T_map_ref, T_cam_ref, T_cam_new):
    T_map_cam = T_map_ref @ np.linalg.inv(T_cam_ref)
    return T_map_cam @ T_cam_new


def check_place_marker(fn):
    from ..marker_slam import update_map  # cv2, scipy: slow to import

    rng = np.random.default_rng(9)
    for _ in range(20):
        T_map_ref, T_cam_ref, T_cam_new = (_random_pose(rng, 3.0) for _ in range(3))
        marker_map = {1: T_map_ref.copy()}
        update_map(marker_map, {1: T_cam_ref, 2: T_cam_new})
        want = marker_map[2]
        got = np.asarray(fn(T_map_ref.copy(), T_cam_ref.copy(), T_cam_new.copy()), dtype=float)
        if got.shape != (4, 4):
            return False, f"return the 4×4 matrix T_map_new; yours has shape {got.shape}."
        if np.allclose(got, T_map_ref @ T_cam_ref @ T_cam_new, atol=1e-9):
            return False, (
                "T_cam_ref maps the reference marker into the camera; to go from the camera to the "
                "reference marker you need the opposite direction."
            )
        if np.allclose(got, invert_transform(T_cam_ref) @ T_cam_new, atol=1e-9):
            return False, (
                "that is the new marker in the reference marker's frame (T_ref_new); the map needs it "
                "in the map's frame: where is the reference marker in the map?"
            )
        if not np.allclose(got, want, atol=1e-9):
            return False, (
                "not the new marker in the map yet: chain the frames map ← reference marker ← camera ← "
                "new marker, so that neighbouring subscripts meet."
            )
    return True, "map[new] = map[ref] · inv(T_cam_ref) · T_cam_new, the line Listing 3 is built on."


def _wrong_place_no_inverse(T_map_ref, T_cam_ref, T_cam_new):
    return T_map_ref @ T_cam_ref @ T_cam_new


def _wrong_place_relative(T_map_ref, T_cam_ref, T_cam_new):
    return np.linalg.inv(T_cam_ref) @ T_cam_new


def _wrong_place_reversed(T_map_ref, T_cam_ref, T_cam_new):
    return T_cam_new @ np.linalg.inv(T_cam_ref) @ T_map_ref


# --------------------------------------------------------------------------- 10.2 where the report's map is worst
#: the choices of 10.2: which third of the markers, in the order they entered the map
PLACEMENT_CHOICES = {"A": "the first third", "B": "the middle third", "C": "the last third"}


def placement_errors(result, truth) -> np.ndarray:
    """Position error (metres) of each marker of a Listing 3 map, in the order the markers entered it.

    Measured in the map's own frame, built on the first marker (``marker_map``: origin
    its centre, z up): the true layout is expressed in the same frame built on the
    true pose of that marker (:func:`lego_slam.marker_slam.marker_map_frame`), with no
    other alignment, so the first marker's error is 0.

    Parameters
    ----------
    result : BaselineResult — from :func:`lego_slam.marker_slam.baseline_map`
    truth : MarkerMap — the true layout
    """
    from ..marker_slam import marker_map_frame  # cv2, scipy: slow to import

    T_mm_true = invert_transform(marker_map_frame(truth.pose(result.order[0])))
    return np.array(
        [np.linalg.norm((T_mm_true @ truth.pose(i))[:3, 3] - result.map.pose(i)[:3, 3]) for i in result.order]
    )


def worst_third() -> str:
    """The choice (``"A"``, ``"B"`` or ``"C"``) of the third of the report's map with the largest mean error."""
    from ..marker_slam import baseline_map  # cv2, scipy: slow to import

    obs, truth = room_spin()
    err = placement_errors(baseline_map(obs), truth)
    thirds = np.array_split(err, 3)
    return "ABC"[int(np.argmax([t.mean() for t in thirds]))]


def check_worst_third(answer):
    choice = letter(answer, PLACEMENT_CHOICES)
    if choice is None:
        return False, letter_hint(PLACEMENT_CHOICES, answer)
    if choice == worst_third():
        return (
            True,
            "every hand-over adds its reference's error: the longer a marker's chain of hand-overs, the farther off.",
        )
    return False, (
        f"not {PLACEMENT_CHOICES[choice]}: a marker's error is its reference's error plus its own — "
        "and its reference's error is that of the marker the reference was placed through, and so on."
    )


# --------------------------------------------------------------------------- 10.3 the camera of one marker
def listing3_with_camera(obs, locate_camera):
    """Listing 3 with its camera step replaced by ``locate_camera(marker_map, detected)``.

    As :func:`lego_slam.marker_slam.baseline_map`: the first marker seen is
    the map frame (turned z-up at the end, as every map of the kit), a marker
    is placed once, through the frame's camera pose, and never revised — but
    the camera pose ``T_map_cam`` of each frame comes from ``locate_camera``
    (``None``: the frame is skipped).  The report's camera step is
    :func:`report_camera`.

    Parameters
    ----------
    obs : Observations — every sighting
    locate_camera : callable ``(marker_map: dict id → T_map_m, detected: dict id → T_cam_m) -> (4, 4) or None``

    Returns
    -------
    MarkerMap — in ``marker_map``: z up, origin the first marker's centre
    """
    from ..marker_slam import MarkerMap, root_to_marker_map  # cv2, scipy: slow to import

    marker_map: dict[int, np.ndarray] = {}
    starts = np.searchsorted(obs.frame, np.arange(obs.n_frames + 1))
    for f in range(obs.n_frames):
        detected: dict[int, np.ndarray] = {}
        for i, T in zip(obs.ids[starts[f] : starts[f + 1]].tolist(), obs.T_cam_m[starts[f] : starts[f + 1]]):
            detected.setdefault(i, T)
        if not detected:
            continue
        if not marker_map:
            marker_map[next(iter(detected))] = np.eye(4)
        T_map_cam = locate_camera({i: T.copy() for i, T in marker_map.items()}, dict(detected))
        if T_map_cam is None:
            continue
        T_map_cam = np.asarray(T_map_cam, dtype=float).reshape(4, 4)
        for i, T_cam_m in detected.items():
            if i not in marker_map:
                marker_map[i] = T_map_cam @ T_cam_m
    ids, root = sorted(marker_map), next(iter(marker_map), -1)
    T = root_to_marker_map()  # the first marker's frame → z-up marker_map
    return MarkerMap(
        ids, T @ np.array([marker_map[i] for i in ids]).reshape(-1, 4, 4), obs.size, obs.dictionary, root
    )


def report_camera(marker_map, detected):
    """Listing 3's camera: through the first detected marker already in the map."""
    ref = next((i for i in detected if i in marker_map), None)
    if ref is None:
        return None
    return marker_map[ref] @ invert_transform(detected[ref])


def solution_locate_camera(marker_map, detected):
    from scipy.spatial.transform import Rotation  # scipy: slow to import

    known = [i for i in detected if i in marker_map]
    if not known:
        return None
    guesses = np.array([marker_map[i] @ np.linalg.inv(detected[i]) for i in known])
    R = Rotation.from_matrix(guesses[:, :3, :3]).mean().as_matrix()
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = guesses[:, :3, 3].mean(axis=0)
    return T


def _two_marker_case():
    """A map of two markers and a frame that sees both; their camera guesses are 10° and 20 cm apart."""
    from scipy.spatial.transform import Rotation  # scipy: slow to import

    rng = np.random.default_rng(3)
    T_map_cam = _random_pose(rng, 2.0)
    T_map = {5: _random_pose(rng, 3.0), 6: _random_pose(rng, 3.0)}
    off = make_transform(Rotation.from_rotvec([0.0, 0.0, np.radians(10.0)]).as_matrix(), [0.2, 0.0, 0.0])
    detected = {
        9: _random_pose(rng, 2.0),  # not in the map yet
        5: invert_transform(T_map_cam) @ T_map[5],
        6: invert_transform(T_map_cam @ off) @ T_map[6],
    }
    return T_map, detected


def check_locate_camera(fn):
    T_map, detected = _two_marker_case()
    if fn({5: T_map[5]}, {9: detected[9]}) is not None:
        return (
            False,
            "when no marker of the frame is in the map yet, the camera cannot be located: return None.",
        )
    got = fn({i: T.copy() for i, T in T_map.items()}, dict(detected))
    if got is None:
        return (
            False,
            "two markers of this frame are in the map: the camera can be located — return its T_map_cam.",
        )
    got = np.asarray(got, dtype=float)
    if got.shape != (4, 4):
        return False, f"return the 4×4 camera pose T_map_cam; yours has shape {got.shape}."
    R = got[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        return False, (
            "the rotation part of your camera pose is not a rotation (RᵀR ≠ I): the entry-by-entry mean "
            "of rotation matrices is not a rotation matrix."
        )
    guesses = [T_map[i] @ invert_transform(detected[i]) for i in (5, 6)]
    if any(np.allclose(got, g, atol=1e-9) for g in guesses):
        return False, (
            "your camera still comes from one marker of the frame, so the markers placed through it "
            "inherit that marker's error alone."
        )
    from ..marker_slam import baseline_map, map_error  # cv2, scipy: slow to import

    obs, truth = room_spin()
    report = map_error(baseline_map(obs).map, truth).position_rmse
    mine = map_error(listing3_with_camera(obs, fn), truth).position_rmse
    if not mine < 0.5 * report:
        return False, (
            f"on room_spin your map is {mine:.2f} m RMS off, the report's {report:.2f} m: "
            "does every known marker of the frame count in your camera pose?"
        )
    return (
        True,
        f"a camera from all the known markers: the map is {mine:.2f} m RMS off instead of {report:.2f} m.",
    )


def _wrong_camera_nearest(marker_map, detected):
    known = [i for i in detected if i in marker_map]
    if not known:
        return None
    ref = min(known, key=lambda i: np.linalg.norm(detected[i][:3, 3]))
    return marker_map[ref] @ np.linalg.inv(detected[ref])


def _wrong_camera_entrywise_mean(marker_map, detected):
    known = [i for i in detected if i in marker_map]
    if not known:
        return None
    return np.mean([marker_map[i] @ np.linalg.inv(detected[i]) for i in known], axis=0)


EXERCISES = [
    Exercise(
        "10.1",
        "placing a new marker",
        "implement",
        check_place_marker,
        solution_place_marker,
        (_wrong_place_no_inverse, _wrong_place_relative, _wrong_place_reversed),
    ),
    Exercise(
        "10.2",
        "where is the report's map worst?",
        "predict",
        check_worst_third,
        "C",
        ("A", "B"),
    ),
    Exercise(
        "10.3",
        "the one-marker camera of Listing 3",
        "find the bug",
        check_locate_camera,
        solution_locate_camera,
        (report_camera, _wrong_camera_nearest, _wrong_camera_entrywise_mean),
    ),
]
