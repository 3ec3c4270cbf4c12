"""How accurate is one marker's pose?  Measured on simulated frames with known ground truth.

The camera is put at a chosen distance and viewing angle in front of a
marker of the world, a frame is rendered with the simulator's camera
(:func:`lego_slam.sim.camera.render_frame`: lens distortion, blur, noise,
gamma), the marker is detected and its pose compared with the truth.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..camera import CameraModel
from ..geometry import invert_transform, make_transform, rotation_angle
from .detect import MarkerDetector
from .pose import estimate_pose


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


def pose_error(T_true: np.ndarray, T_est: np.ndarray) -> tuple[float, float]:
    """``(position error in metres, rotation error in degrees)`` between two ``T_cam_m``."""
    dp = float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))
    da = float(np.degrees(rotation_angle(T_true[:3, :3].T @ T_est[:3, :3])))
    return dp, da


def accuracy_sweep(
    world,
    params,
    marker_id: int,
    distances: Sequence[float],
    angles: Sequence[float],
    rng: np.random.Generator,
    *,
    repeats: int = 1,
    detector: MarkerDetector | None = None,
    use_prior: bool = True,
    prior_error_deg: float = 10.0,
) -> dict[str, np.ndarray]:
    """Pose error of marker ``marker_id`` over a grid of distances and viewing angles.

    Parameters
    ----------
    world : :class:`lego_slam.sim.world.World`
    params : :class:`lego_slam.sim.camera.CameraParams`
    distances : metres; angles : degrees (see :func:`viewpoint`)
    rng : numpy.random.Generator
        Sensor noise of the rendered frames (and the prior's perturbation).
    repeats : int
        Frames per grid point (different noise).
    use_prior : bool
        Disambiguate with a prior ``prior_error_deg`` away from the truth,
        standing for a prediction from the previous frame or a marker map.

    Returns
    -------
    dict of (N,) arrays: ``distance``, ``angle``, ``detected`` (bool),
    ``position_error`` (m), ``angle_error`` (deg), ``ambiguous`` (bool),
    ``rotation_sigma`` (deg), ``reprojection_error`` (px); NaN where not detected.
    """
    from ..sim.camera import render_frame

    marker = next((m for m in world.markers if m.id == marker_id), None)
    if marker is None:
        raise KeyError(f"world has no marker {marker_id}")
    camera = CameraModel.from_camera_info(params.to_camera_info())
    det = detector or MarkerDetector(marker.dictionary)
    rows = []
    for d in distances:
        for a in angles:
            T_map_opt = viewpoint(marker.T_map_marker, d, a)
            truth = invert_transform(T_map_opt) @ marker.T_map_marker
            for _ in range(repeats):
                found = det.detect(render_frame(world, T_map_opt, params, rng))
                hit = np.flatnonzero(found.ids == marker_id)
                if hit.size == 0:
                    rows.append((d, a, False, np.nan, np.nan, False, np.nan, np.nan))
                    continue
                prior = None
                if use_prior:
                    axis = rng.normal(size=3)
                    axis *= np.radians(prior_error_deg) / np.linalg.norm(axis)
                    prior = truth @ make_transform(_rodrigues(axis))
                p = estimate_pose(
                    found.corners[hit[0]], marker.size, camera, marker_id=marker_id, prior=prior
                )
                dp, da = pose_error(truth, p.T_cam_m)
                rows.append((d, a, True, dp, da, p.ambiguous, p.rotation_sigma, p.error))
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
    ]
    return {
        n: np.asarray(c, dtype=bool if n in ("detected", "ambiguous") else float) for n, c in zip(names, cols)
    }


def _rodrigues(v: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.Rodrigues(np.asarray(v, dtype=np.float64).reshape(3))[0]
