"""Synthetic marker sightings with known answers (for tests, benchmarks and teaching).

Projects the corners of a known marker layout into cameras at known poses
(OpenCV's distortion model), keeps the markers fully inside the image, in
front of the camera and facing it, adds Gaussian corner noise and estimates
each sighting's IPPE pose exactly as for real images.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..aruco import estimate_pose, marker_object_points
from ..camera import CameraModel
from ..core.geometry import invert_transform
from .markermap import MarkerMap
from .observe import Observations


@dataclass(frozen=True)
class SyntheticConfig:
    """The simulated detector of :func:`synthetic_observations`.

    Attributes
    ----------
    noise_px : float
        Standard deviation of the corner noise, pixels.
    max_angle_deg : float
        Markers seen more obliquely than this are not detected, degrees.
    max_distance : float
        Nor farther ones, metres.
    """

    noise_px: float = 0.2
    max_angle_deg: float = 60.0
    max_distance: float = 4.0


def synthetic_observations(
    layout: MarkerMap,
    T_map_cam: np.ndarray,
    camera: CameraModel,
    *,
    rng: np.random.Generator | None = None,
    stamps: np.ndarray | None = None,
    config: SyntheticConfig | None = None,
) -> Observations:
    """Sightings of ``layout`` from cameras ``T_map_cam`` (F, 4, 4) (optical frames in the map).

    Parameters
    ----------
    rng : numpy Generator — required for reproducible noise (default seed 0)
    stamps : (F,) float, seconds — default ``0, 1, 2, ...``
    config : SyntheticConfig — corner noise, detection limits (default ``SyntheticConfig()``)
    """
    config = config or SyntheticConfig()
    rng = rng if rng is not None else np.random.default_rng(0)
    T_map_cam = np.asarray(T_map_cam, dtype=float).reshape(-1, 4, 4)
    F = len(T_map_cam)
    stamps = np.arange(F, dtype=float) if stamps is None else np.asarray(stamps, float)
    obj = marker_object_points(layout.size)
    K = camera.K
    half_fov = np.array(
        [max(K[0, 2], camera.width - K[0, 2]) / K[0, 0], max(K[1, 2], camera.height - K[1, 2]) / K[1, 1]]
    )
    fr, ids, cor, T, err, amb = [], [], [], [], [], []
    for f in range(F):
        Tcm_all = invert_transform(T_map_cam[f]) @ layout.T
        for i, Tcm in zip(layout.ids, Tcm_all):
            t = Tcm[:3, 3]
            d = np.linalg.norm(t)
            if t[2] <= 0.1 or d > config.max_distance:
                continue
            normal = Tcm[:3, 2]  # marker z, out of its face
            if -normal @ t / d < np.cos(np.radians(config.max_angle_deg)):
                continue
            pts = obj @ Tcm[:3, :3].T + t
            if np.any(pts[:, 2] <= 0.05):
                continue
            # beyond the field of view the distortion polynomial folds back into the image
            xn = pts[:, :2] / pts[:, 2:]
            if np.any(np.abs(xn) > half_fov):
                continue
            uv, _ = cv2.projectPoints(obj, cv2.Rodrigues(Tcm[:3, :3])[0], t, camera.K, camera.D)
            uv = uv.reshape(4, 2) + rng.normal(0.0, config.noise_px, (4, 2))
            if np.any(uv < 1) or np.any(uv[:, 0] > camera.width - 2) or np.any(uv[:, 1] > camera.height - 2):
                continue
            p = estimate_pose(uv, layout.size, camera, marker_id=int(i))
            fr.append(f)
            ids.append(int(i))
            cor.append(uv)
            T.append(p.T_cam_m)
            err.append(p.error)
            amb.append(p.ambiguous)
    m = len(ids)
    return Observations(
        stamps,
        np.array(fr, dtype=int),
        np.array(ids, dtype=int),
        np.array(cor, dtype=float).reshape(m, 4, 2),
        np.array(T, dtype=float).reshape(m, 4, 4),
        np.array(err, dtype=float),
        np.array(amb, dtype=bool),
        camera,
        layout.size,
        layout.dictionary,
        "synthetic",
    )


def look_at(position: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) ``T_map_cam`` of an optical frame at ``position`` looking at ``target`` (y down)."""
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = position
    return T


def spin_path(
    n: int, centre: tuple[float, float], *, height: float, offset: float = 0.07, turn_deg: float = 380.0
) -> np.ndarray:
    """(n, 4, 4) camera poses of a robot turning on the spot: the report's best capture.

    The camera sits ``offset`` metres in front of the turning axis at ``centre`` (x, y in the
    map, metres), ``height`` metres above the floor, looking straight ahead, and sweeps
    ``turn_deg`` degrees counter-clockwise.

    Examples
    --------
    >>> P = spin_path(5, (2.0, 1.0), height=0.16, turn_deg=360)
    >>> P.shape, np.allclose(P[0, :3, 3], [2.07, 1.0, 0.16]), np.allclose(P[0, :3, 2], [1, 0, 0])
    ((5, 4, 4), True, True)
    """
    out = []
    for t in np.radians(np.linspace(0.0, turn_deg, n)):
        d = np.array([np.cos(t), np.sin(t), 0.0])
        pos = np.array([*centre, height]) + offset * d
        out.append(look_at(pos, pos + d))
    return np.array(out)


def wall_path(
    n: int, box: tuple[float, float, float, float], *, height: float, look: str = "forward"
) -> np.ndarray:
    """(n, 4, 4) camera poses along the rectangle ``box`` = (x0, y0, x1, y1), metres, counter-clockwise.

    ``look="forward"`` points the camera along the drive (a camera fixed to the robot's
    front); ``look="wall"`` turns it to the right-hand side, towards the outer walls.

    Examples
    --------
    >>> P = wall_path(8, (1.0, 1.0, 3.0, 2.0), height=0.16, look="wall")
    >>> np.allclose(P[0, :3, 3], [1, 1, 0.16]), np.allclose(P[0, :3, 2], [0, -1, 0])
    (True, True)
    """
    if look not in ("forward", "wall"):
        raise ValueError(f"look must be 'forward' or 'wall', got {look!r}")
    x0, y0, x1, y1 = box
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], float)
    seg = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    ends = np.concatenate([[0.0], np.cumsum(seg)])
    out = []
    for s in np.linspace(0.0, seg.sum() * 0.999, n):
        k = int(np.searchsorted(ends[1:], s, side="right"))
        u = (corners[k + 1] - corners[k]) / seg[k]
        p = corners[k] + u * (s - ends[k])
        d = u if look == "forward" else np.array([u[1], -u[0]])
        pos = np.array([*p, height])
        out.append(look_at(pos, pos + np.array([*d, 0.0])))
    return np.array(out)
