"""How accurate is one marker's pose?  Simulated frames with known ground truth.

The camera is put at a chosen distance and viewing angle in front of a
marker of the world, a frame is rendered with the simulator's camera
(:func:`lego_slam.sim.camera.render_frame`: lens distortion, blur, noise,
gamma), the marker is detected and its pose compared with the truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..camera import CameraModel
from ..core.geometry import invert_transform, make_transform, rotation_angle
from ..sim.camera import decode_jpeg, encode_jpeg, render_frame
from .detect import MarkerDetector
from .pose import estimate_pose, marker_object_points


def viewpoint(T_map_marker: np.ndarray, distance: float, angle: float, height: float = 0.0) -> np.ndarray:
    """``T_map_optical`` (4, 4) of a camera looking at the marker's centre.

    Parameters
    ----------
    T_map_marker : (4, 4) float
        Marker pose (marker frame: z out of the wall, x right, y up).
    distance : float
        Camera–marker centre distance, metres.
    angle : float
        Viewing angle, degrees: rotation of the line of sight about the
        marker's vertical (y) axis, 0 = face-on, positive towards the
        marker's +x side (what a robot driving past sees).
    height : float
        Camera above (positive) or below the marker centre, metres.

    Examples
    --------
    >>> T = viewpoint(np.eye(4), 2.0, 0.0)
    >>> T[:3, 3].round(6).tolist(), T[:3, 2].round(6).tolist()
    ([0.0, 0.0, 2.0], [0.0, 0.0, -1.0])
    """
    a = np.radians(angle)
    horizontal = np.sqrt(max(distance**2 - height**2, 0.0))
    p = np.array([horizontal * np.sin(a), height, horizontal * np.cos(a)])
    z = -p / np.linalg.norm(p)  # optical axis towards the marker centre
    y = np.array([0.0, -1.0, 0.0])  # image down = marker down
    y = y - (y @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    T_m_opt = make_transform(np.column_stack([x, y, z]), p)
    return np.asarray(T_map_marker, dtype=np.float64) @ T_m_opt


def tilt_floor(corner_sigma: float, size: float, focal: float, distance: float) -> float:
    """Standard deviation (degrees) of the tilt of a face-on square marker from its four corners.

    A marker of side ``s`` face-on at distance ``Z`` tilted by a small ``θ``
    about an axis in its plane moves each corner, relative to the others, by
    ``f s² θ / (4 Z²)`` pixels (the keystone: the near side grows, the far
    side shrinks; everything else a tilt does to first order is a shift the
    translation explains as well).  Four corners with independent noise of
    ``σ`` pixels per coordinate then measure ``θ`` with a standard deviation
    ``σ_θ = σ / (2 · f s² / (4 Z²)) = 2 σ Z² / (f s²)`` radians, per tilt
    axis.  The corners' *width-to-height* ratio adds a second, quadratic
    cue (``cos θ``) that makes the error distribution worse, not better, face-on
    (``docs/benchmarks/aruco.md``).

    Parameters
    ----------
    corner_sigma : float
        Corner noise, pixels (per coordinate).
    size : float
        Marker side, metres.
    focal : float
        Focal length, pixels.
    distance : float
        Camera–marker distance, metres.

    Examples
    --------
    >>> round(tilt_floor(0.025, 0.12, 611.25, 2.0), 2)  # the room's markers, the D435, 2 m
    1.3
    """
    return float(np.degrees(2.0 * corner_sigma * distance**2 / (focal * size**2)))


def pose_error(T_true: np.ndarray, T_est: np.ndarray) -> tuple[float, float]:
    """``(position error in metres, rotation error in degrees)`` between two ``T_cam_m``."""
    dp = float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))
    da = float(np.degrees(rotation_angle(T_true[:3, :3].T @ T_est[:3, :3])))
    return dp, da


@dataclass(frozen=True)
class SweepConfig:
    """The viewpoints and frames of :func:`accuracy_sweep`.

    Attributes
    ----------
    distances : sequence of float
        Camera–marker distances, metres.
    angles : sequence of float
        Viewing angles, degrees (see :func:`viewpoint`); every distance is tried at every angle.
    repeats : int
        Frames per grid point (different noise).
    use_prior : bool
        Disambiguate with a prior ``prior_error_deg`` away from the truth,
        standing for a prediction from the previous frame or a marker map.
    prior_error_deg : float
        Rotation between the prior and the true pose, degrees (about a random axis).
    jpeg_quality : int or None
        Pass every frame through JPEG at this quality first (the bags'
        ``CompressedImage`` stream uses 85); None: no compression.
    """

    distances: Sequence[float]
    angles: Sequence[float]
    repeats: int = 1
    use_prior: bool = True
    prior_error_deg: float = 10.0
    jpeg_quality: int | None = None


def accuracy_sweep(
    world,
    params,
    marker_id: int,
    sweep: SweepConfig,
    rng: np.random.Generator,
    *,
    detector: MarkerDetector | None = None,
) -> dict[str, np.ndarray]:
    """Pose error of marker ``marker_id`` over a grid of distances and viewing angles.

    Parameters
    ----------
    world : :class:`lego_slam.sim.world.World`
    params : :class:`lego_slam.sim.camera.CameraParams`
    marker_id : int
        The marker of ``world`` looked at.
    sweep : SweepConfig
        Distances, angles, frames per viewpoint, prior, JPEG compression.
    rng : numpy.random.Generator
        Sensor noise of the rendered frames (and the prior's perturbation).
    detector : MarkerDetector, optional
        Default ``MarkerDetector`` of the marker's dictionary.

    Returns
    -------
    dict of (N,) arrays: ``distance``, ``angle``, ``detected`` (bool),
    ``position_error`` (m), ``angle_error`` (deg), ``ambiguous`` (bool),
    ``rotation_sigma`` (deg), ``reprojection_error`` (px), ``corner_error``
    (px, RMS distance of the detected corners from the true corners projected
    through the lens); NaN where not detected.
    """
    marker = next((m for m in world.markers if m.id == marker_id), None)
    if marker is None:
        raise KeyError(f"world has no marker {marker_id}")
    camera = CameraModel.from_camera_info(params.to_camera_info())
    det = detector or MarkerDetector(marker.dictionary)
    obj = marker_object_points(marker.size)
    rows = []
    for d in sweep.distances:
        for a in sweep.angles:
            T_map_opt = viewpoint(marker.T_map_marker, d, a)
            truth = invert_transform(T_map_opt) @ marker.T_map_marker
            true_corners = camera.project(obj @ truth[:3, :3].T + truth[:3, 3])
            for _ in range(sweep.repeats):
                frame = render_frame(world, T_map_opt, params, rng)
                if sweep.jpeg_quality is not None:
                    frame = decode_jpeg(encode_jpeg(frame, int(sweep.jpeg_quality)))
                found = det.detect(frame)
                hit = np.flatnonzero(found.ids == marker_id)
                if hit.size == 0:
                    rows.append((d, a, False, np.nan, np.nan, False, np.nan, np.nan, np.nan))
                    continue
                prior = None
                if sweep.use_prior:
                    axis = rng.normal(size=3)
                    axis *= np.radians(sweep.prior_error_deg) / np.linalg.norm(axis)
                    prior = truth @ make_transform(_rodrigues(axis))
                p = estimate_pose(
                    found.corners[hit[0]], marker.size, camera, marker_id=marker_id, prior=prior
                )
                dp, da = pose_error(truth, p.T_cam_m)
                ce = float(np.sqrt(np.mean(np.sum((found.corners[hit[0]] - true_corners) ** 2, axis=1))))
                rows.append((d, a, True, dp, da, p.ambiguous, p.rotation_sigma, p.error, ce))
    cols = list(zip(*rows))
    names = [
        "distance",
        "angle",
        "detected",
        "position_error",
        "angle_error",
        "ambiguous",
        "rotation_sigma",
        "reprojection_error",
        "corner_error",
    ]
    return {
        n: np.asarray(c, dtype=bool if n in ("detected", "ambiguous") else float) for n, c in zip(names, cols)
    }


def _rodrigues(v: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(v, dtype=np.float64).reshape(3))[0]
