"""Which of the world's markers the simulated camera *could* see: the ground truth for detection.

A marker counts as visible when all four corners are in front of the camera
and inside the image (through the real lens distortion), its printed face is
turned towards the camera, and no wall or obstacle taller than the marker's
bottom edge stands between the camera and the marker centre.  Whether
``cv2.aruco`` then finds it depends on its size in pixels, the viewing angle,
blur and noise: that is what detection tests measure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.geometry import invert_transform
from .geometry2d import ray_segment_intersections


@dataclass(frozen=True)
class MarkerView:
    """One marker as the camera sees it.

    Attributes
    ----------
    id : int
    corners : (4, 2) float
        Pixel corners (TL, TR, BR, BL), distorted like the real image.
    distance : float
        Camera to marker centre, metres.
    angle_deg : float
        Angle between the marker's normal and the direction to the camera.
    side_px : float
        Mean edge length in the image, pixels.
    """

    id: int
    corners: np.ndarray
    distance: float
    angle_deg: float
    side_px: float


def visible_markers(
    world, T_map_optical: np.ndarray, camera, *, max_angle_deg: float = 85.0
) -> list[MarkerView]:
    """Markers of ``world`` in view of a camera at ``T_map_optical`` (4, 4) with ``camera`` parameters.

    Parameters
    ----------
    world : World
    T_map_optical : (4, 4) float
        Pose of ``camera_color_optical_frame`` in ``map``.
    camera : CameraParams
        Needs ``K``, ``D``, ``width``, ``height``.
    max_angle_deg : float
        Markers seen more obliquely than this are not counted.
    """
    import cv2  # cv2: slow to import

    T_opt_map = invert_transform(np.asarray(T_map_optical, dtype=float))
    cam_pos = np.asarray(T_map_optical, dtype=float)[:3, 3]
    out: list[MarkerView] = []
    for m in world.markers:
        corners = m.corners()
        pc = corners @ T_opt_map[:3, :3].T + T_opt_map[:3, 3]
        if np.any(pc[:, 2] < 0.05):
            continue
        to_cam = cam_pos - m.position
        dist = float(np.linalg.norm(to_cam))
        angle = float(np.degrees(np.arccos(np.clip(np.dot(m.T_map_marker[:3, 2], to_cam / dist), -1.0, 1.0))))
        if angle > max_angle_deg:
            continue
        # keep to the central field where the distortion polynomial is well-behaved
        xn = pc[:, :2] / pc[:, 2:3]
        if np.any(np.abs(xn[:, 0]) > 0.7) or np.any(np.abs(xn[:, 1]) > 0.55):
            continue
        px, _ = cv2.projectPoints(pc, np.zeros(3), np.zeros(3), camera.K, camera.D)
        px = px.reshape(4, 2)
        if np.any(px < 0) or np.any(px[:, 0] > camera.width - 1) or np.any(px[:, 1] > camera.height - 1):
            continue
        bottom = float(corners[:, 2].min())
        segs = world.segments(min_height=bottom)
        d2 = m.position[:2] - cam_pos[:2]
        horiz = float(np.linalg.norm(d2))
        hit, _ = ray_segment_intersections(cam_pos[:2], (d2 / horiz)[None], segs)
        if hit[0] < horiz - 0.02:
            continue
        side = float(np.mean(np.linalg.norm(px - np.roll(px, -1, axis=0), axis=1)))
        out.append(MarkerView(m.id, px, dist, angle, side))
    return out
