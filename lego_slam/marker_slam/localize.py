"""Camera (and robot) localisation against a fixed marker map.

For each frame, the corners of every visible marker of the map are the
object points of one PnP problem.  Outliers come in whole markers (a marker
that moved, a duplicate id, a wrong ambiguous pose), so the RANSAC samples
markers, not points: every sighting's own pose ``T_map_m · inv(T_cam_m)``,
and the previous frame's pose (tracking), are hypotheses; each is scored by
the markers whose four corners it reprojects within ``threshold`` pixels;
the best one's inliers are refined together (Levenberg–Marquardt over all
their corners), then inliers are re-selected once.  Reprojection is done on
undistorted normalised corners, errors reported in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..core.geometry import invert_transform
from ..core.trajectory import Trajectory
from .markermap import MARKER_MAP_FRAME, MarkerMap
from .observe import Observations


@dataclass
class Localization:
    """Camera poses of the frames of one :class:`Observations`.

    Attributes
    ----------
    stamps : (F,) float, seconds
    T_map_cam : (F, 4, 4) float — optical frame → the marker map's frame
        (:data:`~.markermap.MARKER_MAP_FRAME`); NaN where not located
    n_markers : (F,) int — inlier markers used
    rms : (F,) float, pixels — corner reprojection RMS of the inliers (NaN: not located)
    outlier : (M,) bool — sightings rejected (or of ids not in the map)
    T_base_cam : (4, 4) — mount used for :meth:`base_trajectory`
    """

    stamps: np.ndarray
    T_map_cam: np.ndarray
    n_markers: np.ndarray
    rms: np.ndarray
    outlier: np.ndarray
    T_base_cam: np.ndarray

    @property
    def located(self) -> np.ndarray:
        """(F,) bool: frames with a pose."""
        return ~np.isnan(self.T_map_cam[:, 0, 0])

    def camera_trajectory(self, name: str = "marker localisation (camera)") -> Trajectory:
        ok = self.located
        return Trajectory.from_matrices(
            self.stamps[ok], self.T_map_cam[ok], frame_id=MARKER_MAP_FRAME,
            child_frame_id="camera_color_optical_frame", name=name,
        )  # fmt: skip

    def base_trajectory(self, name: str = "marker localisation") -> Trajectory:
        """``T_map_base = T_map_cam · inv(T_base_cam)`` of the located frames."""
        ok = self.located
        T = self.T_map_cam[ok] @ invert_transform(self.T_base_cam)
        return Trajectory.from_matrices(
            self.stamps[ok], T, frame_id=MARKER_MAP_FRAME, child_frame_id="base_link", name=name
        )


def _project(T_cam_map: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Pinhole projection (normalised coords) of (N, 3) map points; behind the camera → inf."""
    p = pts @ T_cam_map[:3, :3].T + T_cam_map[:3, 3]
    z = p[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = p[:, :2] / z
    uv[z[:, 0] <= 1e-6] = np.inf
    return uv


def locate_frame(
    obj: np.ndarray,
    img: np.ndarray,
    hypotheses: list[np.ndarray],
    *,
    focal: float,
    threshold: float = 3.0,
) -> tuple[np.ndarray | None, np.ndarray, float]:
    """Robust PnP of one frame over whole markers.

    Parameters
    ----------
    obj : (n, 4, 3) float — map corners of the n visible markers, metres
    img : (n, 4, 2) float — their undistorted normalised corners
    hypotheses : list of (4, 4) ``T_map_cam`` candidates
    focal : float — pixels per normalised unit (error scale)
    threshold : float — a marker is an inlier when its corner RMS is below this, pixels

    Returns
    -------
    T_map_cam (4, 4) or None, inlier mask (n,), RMS of the inliers in pixels
    """
    n = len(obj)
    flat = obj.reshape(-1, 3)
    best, best_key = None, None
    for T in hypotheses:
        if not np.all(np.isfinite(T)):
            continue
        uv = _project(invert_transform(T), flat).reshape(n, 4, 2)
        e = focal * np.sqrt(np.mean(np.sum((uv - img) ** 2, axis=2), axis=1))
        inl = e < threshold
        key = (int(inl.sum()), -float(np.sum(np.minimum(e, threshold))))
        if best_key is None or key > best_key:
            best, best_key = (T, inl), key
    if best is None or best_key[0] == 0:
        return None, np.zeros(n, bool), np.nan
    T, inl = best
    for _ in range(2):
        Tcm = invert_transform(T)
        rvec = cv2.Rodrigues(Tcm[:3, :3])[0]
        tvec = Tcm[:3, 3].reshape(3, 1).copy()
        rvec, tvec = cv2.solvePnPRefineLM(
            obj[inl].reshape(-1, 3), img[inl].reshape(-1, 2), np.eye(3), None, rvec, tvec
        )
        Tcm = np.eye(4)
        Tcm[:3, :3] = cv2.Rodrigues(rvec)[0]
        Tcm[:3, 3] = tvec.ravel()
        T = invert_transform(Tcm)
        uv = _project(Tcm, flat).reshape(n, 4, 2)
        e = focal * np.sqrt(np.mean(np.sum((uv - img) ** 2, axis=2), axis=1))
        new = e < threshold
        if not new.any() or np.array_equal(new, inl):
            break
        inl = new
    rms = float(np.sqrt(np.mean(e[inl] ** 2))) if inl.any() else np.nan
    return T, inl, rms


def localize(
    obs: Observations,
    marker_map: MarkerMap,
    *,
    threshold: float = 3.0,
    track: bool = True,
) -> Localization:
    """Locate the camera in every frame of ``obs`` against ``marker_map``.

    Parameters
    ----------
    threshold : float, pixels — marker inlier threshold (corner RMS)
    track : bool — use the previous frame's pose as an extra hypothesis
    """
    corners = marker_map.as_dict()
    mc = marker_map.corners()
    by_id = {int(i): mc[k] for k, i in enumerate(marker_map.ids)}
    norm = obs.normalized()
    focal = 0.5 * (obs.camera.K[0, 0] + obs.camera.K[1, 1])
    F = obs.n_frames
    T_out = np.full((F, 4, 4), np.nan)
    n_mk = np.zeros(F, int)
    rms = np.full(F, np.nan)
    outlier = ~np.isin(obs.ids, marker_map.ids)
    starts = np.searchsorted(obs.frame, np.arange(F + 1))
    prev = None
    for f in range(F):
        idx = np.arange(starts[f], starts[f + 1])
        idx = idx[~outlier[idx]]
        if len(idx) == 0:
            continue
        obj = np.array([by_id[int(i)] for i in obs.ids[idx]])
        hyps = [corners[int(i)] @ invert_transform(obs.T_cam_m[s]) for s, i in zip(idx, obs.ids[idx])]
        if track and prev is not None:
            hyps.insert(0, prev)
        T, inl, e = locate_frame(obj, norm[idx], hyps, focal=focal, threshold=threshold)
        outlier[idx[~inl]] = True
        if T is None:
            continue
        T_out[f], n_mk[f], rms[f] = T, int(inl.sum()), e
        prev = T
    return Localization(obs.stamps.copy(), T_out, n_mk, rms, outlier, obs.T_base_cam)
