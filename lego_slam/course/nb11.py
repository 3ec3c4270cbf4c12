"""Exercises of notebook 11 (localisation): capturing the room, a wider lens, the robot from the camera.

* 10.1 — predict which capture gives the report's chained map (``updateMap``) the
  smaller error: the turn in the middle or the drive facing the walls; the truth is
  computed with the notebook's synthetic sightings (:func:`chained_map_errors`);
* 10.2 — predict how many more markers a wider lens puts into each frame of the turn
  (:func:`markers_per_frame`, the notebook's synthetic sightings again);
* 10.3 — implement ``T_map_base = T_map_cam · inv(T_base_cam)`` (checked against
  :meth:`lego_slam.marker_slam.Localization.base_trajectory`);
* 10.4 — find the bug in an error measurement that compares poses in the map's frame
  with the truth in the world's (:func:`base_errors_with_a_bug`) and fix it.

The synthetic captures are those of the notebook's setup cell: 40 frames, the camera
16 cm above the floor, the turn at (2.4, 1.8) m, the drive 0.7 m inside the outer
walls, 0.2 px of corner noise drawn with seed 0.  Poses are (4, 4) homogeneous
transforms, metres; ``T_a_b`` maps coordinates of frame ``b`` into frame ``a``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..core import data
from ..core import geometry as geo
from ..io import open_recording
from ..sim.world import load_world
from .exercise import Exercise, letter, letter_hint

#: the notebook's synthetic captures
FRAMES = 40  # frames per capture
HEIGHT = 0.16  # camera above the floor, metres
CENTRE = (2.4, 1.8)  # where the robot turns on the spot, metres
BOX = (0.7, 0.7, 5.0 - 0.7, 4.0 - 0.7)  # the drive: a rectangle 0.7 m inside the outer walls, metres
NOISE_PX = 0.2  # corner noise, pixels

#: focal lengths (pixels) of exercise 10.2: the D435's lens and a wider one
D435_FX = 611.6
WIDE_FX = 400.0


@lru_cache(maxsize=1)
def _room():
    """The true marker layout of ``worlds/room.yaml`` and the camera of the bundled recordings."""
    from ..camera import CameraModel  # cv2: slow to import
    from ..marker_slam import true_map  # cv2, scipy: slow to import

    truth = true_map(load_world(data.path("worlds/room.yaml")))
    camera = CameraModel.from_camera_info(open_recording(data.path("bags/room_spin")).camera())
    return truth, camera


def _sightings(layout, poses, camera):
    """The notebook's synthetic sightings of ``layout`` from camera poses ``(F, 4, 4)`` (seed 0)."""
    from ..marker_slam.synthetic import SyntheticConfig, synthetic_observations  # cv2, scipy: slow to import

    config = SyntheticConfig(noise_px=NOISE_PX)
    return synthetic_observations(layout, poses, camera, rng=np.random.default_rng(0), config=config)


# --------------------------------------------------------------------------- 10.1 which capture
#: the choices of 10.1
CAPTURE_CHOICES = {
    "A": "the 360° turn in the middle",
    "B": "the drive along the walls, facing them",
    "C": "about the same (within a factor of two)",
}


@lru_cache(maxsize=1)
def chained_map_errors() -> dict[str, float]:
    """Position RMSE (metres) of the report's chained map for the captures ``"A"`` and ``"B"`` of 10.1.

    The captures of notebook 11, section 1: the turn in the middle
    (:func:`~lego_slam.marker_slam.synthetic.spin_path`) and the drive facing the
    walls (:func:`~lego_slam.marker_slam.synthetic.wall_path` with ``look="wall"``),
    mapped by :func:`~lego_slam.marker_slam.baseline_map` and scored with
    :func:`~lego_slam.marker_slam.map_error`.
    """
    from ..marker_slam import baseline_map, map_error  # cv2, scipy: slow to import
    from ..marker_slam.synthetic import spin_path, wall_path  # cv2, scipy: slow to import

    truth, camera = _room()
    paths = {
        "A": spin_path(FRAMES, CENTRE, height=HEIGHT),
        "B": wall_path(FRAMES, BOX, height=HEIGHT, look="wall"),
    }
    return {
        k: float(map_error(baseline_map(_sightings(truth, P, camera)).map, truth).position_rmse)
        for k, P in paths.items()
    }


def better_capture() -> str:
    """The choice of 10.1: ``"A"`` or ``"B"`` when one error is less than half the other, else ``"C"``."""
    e = chained_map_errors()
    if e["A"] < e["B"] / 2:
        return "A"
    if e["B"] < e["A"] / 2:
        return "B"
    return "C"


def check_capture(answer):
    choice = letter(answer, CAPTURE_CHOICES)
    if choice is None:
        return False, letter_hint(CAPTURE_CHOICES, answer)
    if choice == better_capture():
        return True, (
            "from 70 cm each marker's own pose is good, so every hand-over passes on little error; "
            "from the middle each one passes on the orientation error of a marker 2 m away."
        )
    return False, (
        f"not {CAPTURE_CHOICES[choice]}: the chained map is only as good as the single-marker poses it "
        "chains — how far away are the markers in each capture, and what does a small orientation error "
        "of the reference marker do to a marker placed through it?"
    )


# --------------------------------------------------------------------------- 10.2 a wider lens
#: the choices of 10.2: markers per frame with the wide lens, compared with the D435's
LENS_CHOICES = {
    "A": "about as many (less than 1.2 times)",
    "B": "about one and a half times as many (1.2 to 2.2 times)",
    "C": "about three times as many (more than 2.2 times)",
}


@lru_cache(maxsize=2)
def markers_per_frame(fx: float) -> float:
    """Mean markers per frame of the notebook's synthetic turn through an undistorted lens of focal length ``fx`` (pixels)."""
    from ..camera import CameraModel  # cv2: slow to import
    from ..marker_slam.synthetic import spin_path  # cv2, scipy: slow to import

    truth, camera = _room()
    K = camera.K.copy()
    K[0, 0] = K[1, 1] = fx
    lens = CameraModel(K, camera.D * 0, camera.width, camera.height)
    obs = _sightings(truth, spin_path(FRAMES, CENTRE, height=HEIGHT), lens)
    return float(np.bincount(obs.frame, minlength=FRAMES).mean())


def wider_lens() -> str:
    """The choice of 10.2 from the ratio of markers per frame, ``WIDE_FX`` against ``D435_FX``."""
    ratio = markers_per_frame(WIDE_FX) / markers_per_frame(D435_FX)
    return "A" if ratio < 1.2 else ("B" if ratio < 2.2 else "C")


def check_lens(answer):
    choice = letter(answer, LENS_CHOICES)
    if choice is None:
        return False, letter_hint(LENS_CHOICES, answer)
    if choice == wider_lens():
        return True, (
            "the frame takes in a wider stretch of wall, so more markers at once — "
            "each of them smaller in the image."
        )
    return False, (
        f"not {LENS_CHOICES[choice]}: from the middle of the room the walls are about 2 m away; "
        "how wide is the stretch of wall a 55° and a 77° lens take in at that distance "
        "(half of it is distance × tan(half the angle))?"
    )


# --------------------------------------------------------------------------- 10.3 the robot from the camera
def _random_pose(rng: np.random.Generator, reach: float) -> np.ndarray:
    """A (4, 4) pose with any orientation and a position within ``reach`` metres."""
    roll, pitch, yaw = rng.uniform(-np.pi, np.pi, 3)
    return geo.make_transform(geo.rpy_to_matrix(roll, pitch * 0.5, yaw), rng.uniform(-reach, reach, 3))


def _robot_mount() -> np.ndarray:
    """A camera mount like the robot's: the optical frame (z forward, x right, y down) 7 cm ahead, 16 cm up."""
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # optical axes in base_link
    return geo.make_transform(R, [0.07, 0.0, 0.16])


def solution_base_from_camera(T_map_cam, T_base_cam):
    return T_map_cam @ np.linalg.inv(T_base_cam)


def _kit_base(T_map_cam: np.ndarray, T_base_cam: np.ndarray) -> np.ndarray:
    """``T_map_base`` of every frame as :class:`~lego_slam.marker_slam.Localization` computes it."""
    from ..marker_slam import Localization  # cv2, scipy: slow to import

    F = len(T_map_cam)
    loc = Localization(
        np.arange(F, dtype=float),
        T_map_cam,
        np.ones(F, dtype=int),
        np.zeros(F),
        np.zeros(0, bool),
        T_base_cam,
    )
    return loc.base_trajectory().matrices


def check_base_from_camera(fn):
    rng = np.random.default_rng(10)
    T_map_cam = np.array([_random_pose(rng, 3.0) for _ in range(25)])
    for mount in (_robot_mount(), _random_pose(rng, 0.3), _random_pose(rng, 0.3)):
        got = np.asarray(fn(T_map_cam.copy(), mount.copy()), dtype=float)
        if got.shape != T_map_cam.shape:
            return False, f"return one (4, 4) pose per frame, shape {T_map_cam.shape}; yours is {got.shape}."
        want = _kit_base(T_map_cam, mount)
        if np.allclose(got, want, atol=1e-8):
            continue
        inv = geo.invert_transform(mount)
        if np.allclose(got, T_map_cam @ mount, atol=1e-8):
            return False, (
                "T_base_cam takes camera coordinates into base_link; you need the opposite direction, "
                "from base_link to the camera, to continue the chain map ← camera ← base_link."
            )
        if np.allclose(got, inv @ T_map_cam, atol=1e-8) or np.allclose(got, mount @ T_map_cam, atol=1e-8):
            return False, (
                "the mount is on the wrong side: T_map_cam must come first (map ← camera), "
                "then the step from the camera to base_link."
            )
        return (
            False,
            "not T_map_base yet: chain map ← camera ← base_link so that neighbouring subscripts meet.",
        )
    return (
        True,
        "T_map_base = T_map_cam · inv(T_base_cam): from the camera's pose, one mount back to the robot.",
    )


def _wrong_base_no_inverse(T_map_cam, T_base_cam):
    return T_map_cam @ T_base_cam


def _wrong_base_left(T_map_cam, T_base_cam):
    return np.linalg.inv(T_base_cam) @ T_map_cam


# --------------------------------------------------------------------------- 10.4 errors of two metres
def base_errors_with_a_bug(T_map_cam, T_base_cam, T_world_base):
    """Position error (metres) of each localised base_link against the true one (it has a bug).

    ``T_map_cam`` (F, 4, 4) are the located camera poses, ``T_base_cam`` (4, 4) the
    mount, ``T_world_base`` (F, 4, 4) the true base_link poses at the same times.
    """
    T_map_base = T_map_cam @ np.linalg.inv(T_base_cam)
    return np.linalg.norm(T_map_base[:, :3, 3] - T_world_base[:, :3, 3], axis=1)


def solution_base_errors(T_map_cam, T_base_cam, T_world_base, T_world_map):
    T_world_est = T_world_map @ T_map_cam @ np.linalg.inv(T_base_cam)
    return np.linalg.norm(T_world_est[:, :3, 3] - T_world_base[:, :3, 3], axis=1)


def _errors_case(rng: np.random.Generator):
    """Located cameras in a marker map (z up, origin a wall marker), the truth in the world, a few cm off."""
    T_world_map = geo.make_transform(geo.rpy_to_matrix(0.0, 0.0, rng.uniform(-np.pi, np.pi)), [4.2, 0.0, 0.2])
    T_map_cam = np.array([_random_pose(rng, 3.0) for _ in range(30)])
    mount = _robot_mount()
    T_world_base = T_world_map @ _kit_base(T_map_cam, mount)
    T_world_base[:, :3, 3] += rng.normal(0.0, 0.03, (30, 3))  # the localisation's error
    return T_map_cam, mount, T_world_base, T_world_map


def check_base_errors(fn):
    rng = np.random.default_rng(104)
    for _ in range(3):
        T_map_cam, mount, T_world_base, T_world_map = _errors_case(rng)
        args = (T_map_cam.copy(), mount.copy(), T_world_base.copy(), T_world_map.copy())
        got = np.asarray(fn(*args), dtype=float).reshape(-1)
        est = T_world_map @ _kit_base(T_map_cam, mount)
        want = np.linalg.norm(est[:, :3, 3] - T_world_base[:, :3, 3], axis=1)
        if got.shape != want.shape:
            return False, f"return one error (metres) per frame, shape {want.shape}; yours is {got.shape}."
        if np.allclose(got, want, atol=1e-9):
            continue
        if np.allclose(got, base_errors_with_a_bug(T_map_cam, mount, T_world_base), atol=1e-9):
            return False, (
                "these are still the buggy errors: the located poses are in the map's frame (centred on "
                "its first marker), the truth in the world's — bring them into one frame before subtracting."
            )
        T_map_base = _kit_base(T_map_cam, mount)
        wrong_side = T_map_base @ T_world_map
        backwards = geo.invert_transform(T_world_map) @ T_map_base
        for T in (wrong_side, backwards):
            if np.allclose(got, np.linalg.norm(T[:, :3, 3] - T_world_base[:, :3, 3], axis=1), atol=1e-9):
                return False, (
                    "the map's frame is used, but not the right way: T_world_map takes map coordinates "
                    "into the world, so chain world ← map ← base_link."
                )
        return False, (
            "not the errors yet: move each located base_link into the world (world ← map ← camera ← "
            "base_link), then take the distance to the true position."
        )
    return True, "errors are only meaningful between poses in the same frame: here the world's."


def _wrong_errors_no_alignment(T_map_cam, T_base_cam, T_world_base, T_world_map):
    return base_errors_with_a_bug(T_map_cam, T_base_cam, T_world_base)


def _wrong_errors_right_side(T_map_cam, T_base_cam, T_world_base, T_world_map):
    T = T_map_cam @ np.linalg.inv(T_base_cam) @ T_world_map
    return np.linalg.norm(T[:, :3, 3] - T_world_base[:, :3, 3], axis=1)


def _wrong_errors_inverse(T_map_cam, T_base_cam, T_world_base, T_world_map):
    T = np.linalg.inv(T_world_map) @ T_map_cam @ np.linalg.inv(T_base_cam)
    return np.linalg.norm(T[:, :3, 3] - T_world_base[:, :3, 3], axis=1)


EXERCISES = [
    Exercise(
        "11.1",
        "which capture makes the better chained map?",
        "predict",
        check_capture,
        "B",
        ("A", "C"),
    ),
    Exercise(
        "11.2",
        "a wider lens",
        "predict",
        check_lens,
        "B",
        ("A", "C"),
    ),
    Exercise(
        "11.3",
        "the robot from the camera",
        "implement",
        check_base_from_camera,
        solution_base_from_camera,
        (_wrong_base_no_inverse, _wrong_base_left),
    ),
    Exercise(
        "11.4",
        "errors of metres",
        "find the bug",
        check_base_errors,
        solution_base_errors,
        (_wrong_errors_no_alignment, _wrong_errors_right_side, _wrong_errors_inverse),
    ),
]
