"""Marker pose ``T_cam_m`` with ``cv2.solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)``, and frames.

See the package docstring (:mod:`lego_slam.aruco`) for the marker frame and
the planar ambiguity.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..camera import CameraModel
from ..core.errors import MarkerError, RecordingError
from ..core.geometry import invert_transform, make_transform, rotation_angle
from ..io import frames
from .detect import MarkerDetection


def marker_object_points(size: float) -> np.ndarray:
    """(4, 3) float64 corners of a marker of side ``size`` metres in the marker frame (TL, TR, BR, BL)."""
    h = float(size) / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass
class MarkerPose:
    """Pose of one detected marker.

    Attributes
    ----------
    id : int
    size : float
        Marker side, metres.
    T_cam_m : (4, 4) float64
        Marker frame → camera optical frame (the chosen solution).
    error : float
        RMS reprojection error of the four corners (root of the mean squared
        pixel distance, as ``cv2.calibrateCamera`` reports it), pixels.
    ambiguous : bool
        ``ratio`` above the threshold and the two solutions more than 1 degree
        apart: the other solution fits almost as well.
    ratio : float
        ``error / error_alt`` in [0, 1]; near 1 means ambiguous.
    T_alt : (4, 4) float64
        The other IPPE solution.
    error_alt : float
        Its RMS reprojection error, pixels.
    covariance : (6, 6) float64, property
        Covariance of ``[ω, t]`` (rad, metres, optical frame; ``ω`` a small
        rotation ``R ← exp([ω]×) R``, ``t`` the translation): the
        first-order ``σ² (JᵀJ)⁻¹`` for independent corner noise of
        ``corner_sigma`` px (``J`` the projection Jacobian), plus ``w δ δᵀ``
        with ``δ`` the difference between the two IPPE solutions and ``w`` the
        other one's probability for that noise (``1 / (1 + exp(4 (e_alt² − e²) / 2σ²))``):
        the second moment, about the chosen pose, of the two-solution mixture.  Face-on the first-order term alone is a lower bound
        on the true spread: the tilt is then set as much by the marker's
        width-to-height ratio, a second-order cue (``docs/benchmarks/aruco.md``).
    """

    id: int
    size: float
    T_cam_m: np.ndarray
    error: float
    ambiguous: bool
    ratio: float
    T_alt: np.ndarray
    error_alt: float
    corner_sigma: float = 0.1
    camera: CameraModel | None = field(default=None, repr=False, compare=False)

    @property
    def covariance(self) -> np.ndarray:
        if self.camera is None:
            raise MarkerError(f"marker {self.id}: pose has no camera to compute its covariance")
        C = _covariance(marker_object_points(self.size), self.T_cam_m, self.camera, self.corner_sigma)
        # the other IPPE solution, weighted by how well it explains the corners against this one
        # (sums of squared corner residuals 4 e^2, Gaussian noise of corner_sigma)
        gap = 4.0 * (self.error_alt**2 - self.error**2) / (2.0 * self.corner_sigma**2)
        weight = 1.0 / (1.0 + np.exp(min(max(gap, -50.0), 50.0)))
        if weight > 1e-6:
            w = cv2.Rodrigues(self.T_alt[:3, :3] @ self.T_cam_m[:3, :3].T)[0].ravel()
            d = np.concatenate([w, self.T_alt[:3, 3] - self.T_cam_m[:3, 3]])
            C = C + weight * np.outer(d, d)
        return C

    @property
    def rotation_sigma(self) -> float:
        """Largest standard deviation of the orientation, degrees (from ``covariance``)."""
        return float(np.degrees(np.sqrt(max(np.linalg.eigvalsh(self.covariance[:3, :3]).max(), 0.0))))

    @property
    def position_sigma(self) -> float:
        """Standard deviation of the marker centre (3-D, root of the trace), metres."""
        return float(np.sqrt(max(np.trace(self.covariance[3:, 3:]), 0.0)))

    @property
    def rvec(self) -> np.ndarray:
        """(3,) Rodrigues vector of ``T_cam_m`` (for ``cv2.drawFrameAxes``)."""
        return cv2.Rodrigues(self.T_cam_m[:3, :3])[0].ravel()

    @property
    def tvec(self) -> np.ndarray:
        """(3,) marker centre in the optical frame, metres."""
        return self.T_cam_m[:3, 3].copy()

    @property
    def distance(self) -> float:
        """Camera–marker centre distance, metres."""
        return float(np.linalg.norm(self.T_cam_m[:3, 3]))


@dataclass(frozen=True)
class PoseConfig:
    """Settings of :func:`estimate_pose` and :func:`estimate_poses`.

    Attributes
    ----------
    ambiguity_threshold : float
        ``error / error_alt`` above which the pose is flagged ambiguous.
    corner_sigma : float
        Corner noise, pixels, assumed for :attr:`MarkerPose.covariance`.
    refine : bool
        Polish both IPPE solutions by minimising the reprojection error.
    """

    ambiguity_threshold: float = 0.5
    corner_sigma: float = 0.1
    refine: bool = True


def _rt_to_T(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    # Listing 2 of the report: rvec --Rodrigues--> R; T = [R t; 0 1]
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))
    return make_transform(R, np.asarray(tvec, dtype=np.float64).reshape(3))


def estimate_pose(
    corners: np.ndarray,
    size: float,
    camera: CameraModel,
    *,
    marker_id: int = -1,
    prior: np.ndarray | None = None,
    config: PoseConfig | None = None,
) -> MarkerPose:
    """Pose of one square marker from its four corners (IPPE_SQUARE, then Gauss–Newton).

    IPPE solves the pose in closed form from the marker's homography; it is
    not the pose that minimises the reprojection error, and near face-on it
    can be several degrees off (``docs/benchmarks/aruco.md``).  Each of its
    two solutions is therefore polished with ``cv2.solvePnPRefineVVS``
    (Gauss–Newton on the reprojection error; as accurate as
    ``solvePnPRefineLM`` here, and faster) before they are compared.

    Parameters
    ----------
    corners : (4, 2) float, pixels, TL, TR, BR, BL (in the image ``camera`` describes)
    size : float
        Marker side, metres.
    camera : CameraModel
        Intrinsics and distortion of that image (``camera.rectified()`` for rectified images).
    marker_id : int
        Id recorded in the pose (and named in error messages).
    prior : (4, 4) float, optional
        Expected ``T_cam_m``; an ambiguous pose takes the solution closest to it in rotation.
    config : PoseConfig, optional
        Ambiguity threshold, corner noise for the covariance, refinement (default ``PoseConfig()``).
    """
    config = config or PoseConfig()
    img = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    obj = marker_object_points(size)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, camera.K, camera.D, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if n < 1:
        raise MarkerError(f"marker {marker_id}: IPPE found no pose for corners {img.tolist()}")
    rvecs, tvecs = list(rvecs[:n]), list(tvecs[:n])
    errs = np.array([_rms(obj, img, r, t, camera) for r, t in zip(rvecs, tvecs)])
    if config.refine:
        # polish the better solution, and the other one when it could compete
        first = int(np.argmin(errs))
        for i in range(n):
            if i == first or errs[first] > 0.3 * errs[i]:
                rvecs[i], tvecs[i] = cv2.solvePnPRefineVVS(
                    obj, img, camera.K, camera.D, rvecs[i].copy(), tvecs[i].copy()
                )
                errs[i] = _rms(obj, img, rvecs[i], tvecs[i], camera)
    Ts = [_rt_to_T(r, t) for r, t in zip(rvecs, tvecs)]
    order = np.argsort(errs[:n])
    best, alt = int(order[0]), int(order[-1])
    e_best, e_alt = float(errs[best]), float(errs[alt])
    if n < 2:
        ratio = 0.0
    else:
        ratio = e_best / e_alt if e_alt > 0 else 1.0
    # two solutions that explain the corners equally well and really differ (after refinement
    # both may have settled in the same minimum: then there is nothing to choose)
    apart = n >= 2 and np.degrees(rotation_angle(Ts[best][:3, :3].T @ Ts[alt][:3, :3])) > 1.0
    ambiguous = bool(ratio > config.ambiguity_threshold and apart)
    if ambiguous and prior is not None and n >= 2:
        Rp = np.asarray(prior, dtype=np.float64)[:3, :3]
        d = [rotation_angle(Rp.T @ Ts[i][:3, :3]) for i in (best, alt)]
        if d[1] < d[0]:
            best, alt, e_best, e_alt = alt, best, e_alt, e_best
    return MarkerPose(
        int(marker_id),
        float(size),
        Ts[best],
        e_best,
        bool(ambiguous),
        ratio,
        Ts[alt],
        e_alt,
        float(config.corner_sigma),
        camera,
    )


def _rms(obj: np.ndarray, img: np.ndarray, rvec, tvec, camera: CameraModel) -> float:
    uv, _ = cv2.projectPoints(obj, rvec, tvec, camera.K, camera.D)
    return float(np.sqrt(np.mean(np.sum((uv.reshape(-1, 2) - img) ** 2, axis=1))))


def _covariance(obj: np.ndarray, T: np.ndarray, camera: CameraModel, sigma: float) -> np.ndarray:
    """``σ² (JᵀJ)⁻¹`` over ``[ω, t]``: a small rotation ``R ← exp([ω]×) R`` (optical frame) and the translation.

    (The Jacobian of ``projectPoints`` is over the Rodrigues vector, whose scale
    differs from an angle by up to π/2 for face-on poses, rotations near π.)
    """
    J = np.empty((2 * len(obj), 6))
    base = _project(obj, T, camera)
    h = 1e-6
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        J[:, k] = (_project(obj, _perturb(T, d), camera) - base) / h
    return sigma**2 * np.linalg.pinv(J.T @ J)


def _perturb(T: np.ndarray, d: np.ndarray) -> np.ndarray:
    out = T.copy()
    out[:3, :3] = cv2.Rodrigues(np.asarray(d[:3], dtype=np.float64))[0] @ T[:3, :3]
    out[:3, 3] = T[:3, 3] + d[3:]
    return out


def _project(obj: np.ndarray, T: np.ndarray, camera: CameraModel) -> np.ndarray:
    return camera.project(obj @ T[:3, :3].T + T[:3, 3]).ravel()


def estimate_poses(
    detection: MarkerDetection,
    sizes: float | Mapping[int, float],
    camera: CameraModel,
    *,
    priors: Mapping[int, np.ndarray] | None = None,
    config: PoseConfig | None = None,
) -> list[MarkerPose]:
    """Pose of every detected marker (the report's Listing 2, one ``T_cam_m`` per id).

    ``sizes`` is one side length for all markers or a mapping id → side
    (metres); markers whose id is not in the mapping get no pose.
    ``priors`` maps ids to expected ``T_cam_m``; ``config`` is passed on
    (see :func:`estimate_pose`).
    """
    out = []
    for mid, c in zip(detection.ids.tolist(), detection.corners):
        if isinstance(sizes, Mapping):
            if mid not in sizes:
                continue
            s = sizes[mid]
        else:
            s = sizes
        prior = None if priors is None else priors.get(mid)
        out.append(estimate_pose(c, s, camera, marker_id=mid, prior=prior, config=config))
    return out


def camera_mount(recording, base_frame: str | None = None, optical_frame: str | None = None) -> np.ndarray:
    """``T_base_optical`` (4, 4): the recording's static TF chain from the robot's base frame to its camera.

    Parameters
    ----------
    recording : Recording
    base_frame : str, optional
        The robot's base frame (``--base-frame``); default the one
        :func:`lego_slam.io.frames.base_frame` finds in the TF tree (the frame
        under ``odom``, ``base_link`` or ``base_footprint``).
    optical_frame : str, optional
        The camera's optical frame; default the ``frame_id`` of the
        recording's camera info (else of its images).

    The chain may be of any depth (``base_footprint → base_link →
    camera_link → camera_color_optical_frame``).  The report found this
    transform was needed before marker poses stopped "wandering" as the robot
    moved.

    Raises
    ------
    RecordingError
        The recording has no TF, or no static chain joins the two frames (the
        message names both).
    """
    if optical_frame is None:
        try:
            optical_frame = recording.camera().frame_id
        except RecordingError:  # no camera_info topic: the images name their frame too
            optical_frame = recording.image().frame_id
    name = recording.path.name
    try:
        base = frames.base_frame(recording.tf, base_frame)
        if base is None:
            raise RecordingError(
                f"{name}: has no TF: cannot place the camera frame {optical_frame!r} on the robot"
            )
        return np.asarray(frames.sensor_mount(recording.tf, base, optical_frame, what="camera"), dtype=float)
    except RecordingError as exc:
        msg = str(exc)
        if not recording.tf.source and msg.startswith("tf: "):
            msg = f"{name}: {msg[4:]}"
        raise RecordingError(msg) from None


def poses_in_frame(poses: list[MarkerPose], T_frame_optical: np.ndarray) -> dict[int, np.ndarray]:
    """Marker poses in another frame: id → ``T_frame_m = T_frame_optical @ T_cam_m`` (4, 4).

    With ``T_frame_optical = camera_mount(rec)`` this gives ``T_base_m``.
    A marker seen twice keeps the pose with the smaller reprojection error.
    """
    T = np.asarray(T_frame_optical, dtype=np.float64).reshape(4, 4)
    best: dict[int, MarkerPose] = {}
    for p in poses:
        if p.id not in best or p.error < best[p.id].error:
            best[p.id] = p
    return {i: T @ p.T_cam_m for i, p in best.items()}


def camera_in_marker(pose: MarkerPose) -> np.ndarray:
    """``T_m_cam`` (4, 4): where the camera is in the marker's frame."""
    return invert_transform(pose.T_cam_m)
