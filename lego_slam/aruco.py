"""ArUco markers: detection with OpenCV's current API and the pose ``T_cam_m`` of each marker.

OpenCV 4.7 and later (and 5.x) dropped ``cv2.aruco.detectMarkers`` as a free
function and ``cv2.aruco.estimatePoseSingleMarkers`` altogether.  The current
way, used here, is a :class:`cv2.aruco.ArucoDetector` for the corners and
``cv2.solvePnPGeneric(..., flags=cv2.SOLVEPNP_IPPE_SQUARE)`` for the pose
(the constant by name: its integer differs between OpenCV 4 and 5).

Conventions
-----------
Corners come in OpenCV's order: top-left, top-right, bottom-right,
bottom-left as printed on the marker.  The marker frame ``m`` has its origin
at the marker centre, x to the right, y up and z out of the printed face
(towards a camera that sees it), so the corners are at
``(-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0)`` for a
marker of side ``s`` metres (the simulator uses the same frame).
``T_cam_m`` (4, 4) maps marker-frame points into the camera's optical frame
(x right, y down, z forward): ``p_cam = T_cam_m @ p_m``.

The planar ambiguity
--------------------
A square seen from afar or nearly face-on looks almost the same when it is
tilted by +θ or by −θ about an axis in its plane: perspective cues are then
smaller than the corner noise.  IPPE returns both poses with their
reprojection errors; we keep the one with the smaller error and call the
pose *ambiguous* when ``error_best / error_other`` exceeds a threshold (the
two explain the corners almost equally well).  With a prior (e.g. the
pose predicted from the previous frame or from a marker map) an ambiguous
pose takes the solution whose rotation is closest to the prior's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from .camera import CameraModel
from .errors import MarkerError, RecordingError
from .geometry import invert_transform, make_transform, rotation_angle

REFINEMENT = {
    "lines": cv2.aruco.CORNER_REFINE_NONE,  # OpenCV's polygon, then refine_corners_lines()
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}


def dictionary_names() -> list[str]:
    """Names of OpenCV's predefined dictionaries (``"DICT_6X6_250"``, ...)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n == n.upper())


def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    """A predefined dictionary by name; raises :class:`MarkerError` listing the valid names."""
    key = str(name).strip().upper()
    if not key.startswith("DICT_"):
        key = "DICT_" + key
    if key not in dictionary_names():
        raise MarkerError(f"unknown ArUco dictionary {name!r}; known: {', '.join(dictionary_names())}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, key))


def marker_object_points(size: float) -> np.ndarray:
    """(4, 3) float64 corners of a marker of side ``size`` metres in the marker frame (TL, TR, BR, BL)."""
    h = float(size) / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass
class MarkerDetection:
    """Markers found in one image.

    Attributes
    ----------
    ids : (N,) int32
    corners : (N, 4, 2) float32
        Pixels, corners TL, TR, BR, BL of each marker.
    rejected : int
        Number of square candidates whose bits did not decode.
    rejected_corners : (R, 4, 2) float32
        Those candidates (for drawing).
    """

    ids: np.ndarray
    corners: np.ndarray
    rejected: int
    rejected_corners: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    def corners_of(self, marker_id: int) -> np.ndarray:
        """(4, 2) corners of ``marker_id`` (the first one, if seen twice); ``KeyError`` if absent."""
        hit = np.flatnonzero(self.ids == marker_id)
        if hit.size == 0:
            raise KeyError(f"marker {marker_id} not detected (seen: {self.ids.tolist()})")
        return self.corners[hit[0]]


class MarkerDetector:
    """An :class:`cv2.aruco.ArucoDetector` with its settings.

    Parameters
    ----------
    dictionary : str
        Predefined dictionary name, e.g. ``"DICT_6X6_250"``.
    refinement : str
        Corner refinement: ``"lines"`` (default: edge lines fitted to sub-pixel
        gradient peaks, :func:`refine_corners_lines`), OpenCV's ``"subpix"``,
        ``"contour"``, ``"apriltag"``, or ``"none"``.
    **params
        Any attribute of :class:`cv2.aruco.DetectorParameters`
        (``adaptiveThreshWinSizeMax=30``, ``cornerRefinementWinSize=5``, ...).

    Examples
    --------
    >>> det = MarkerDetector("DICT_4X4_50")
    >>> img = np.full((200, 200), 255, np.uint8)
    >>> img[50:150, 50:150] = cv2.aruco.generateImageMarker(get_dictionary("DICT_4X4_50"), 7, 100)
    >>> found = det.detect(img)
    >>> found.ids.tolist(), found.corners[0, 0].round().tolist()
    ([7], [50.0, 50.0])
    """

    def __init__(self, dictionary: str = "DICT_6X6_250", *, refinement: str = "lines", **params) -> None:
        self.dictionary_name = dictionary
        self.refinement = refinement
        self.dictionary = get_dictionary(dictionary)
        p = cv2.aruco.DetectorParameters()
        if refinement not in REFINEMENT:
            raise MarkerError(f"unknown corner refinement {refinement!r}; use one of {sorted(REFINEMENT)}")
        p.cornerRefinementMethod = REFINEMENT[refinement]
        for key, value in params.items():
            if not hasattr(p, key):
                raise MarkerError(f"cv2.aruco.DetectorParameters has no parameter {key!r}")
            setattr(p, key, value)
        self.parameters = p
        self.detector = cv2.aruco.ArucoDetector(self.dictionary, p)

    def detect(self, image: np.ndarray) -> MarkerDetection:
        """Detect markers in a BGR ``(H, W, 3)`` or grayscale ``(H, W)`` uint8 image."""
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        corners, ids, rejected = self.detector.detectMarkers(gray)
        n = 0 if ids is None else len(ids)
        c = np.array(corners, dtype=np.float32).reshape(n, 4, 2)
        r = np.array(rejected, dtype=np.float32).reshape(len(rejected), 4, 2)
        if self.refinement == "lines" and n:
            c = refine_corners_lines(gray, c, cells=self.dictionary.markerSize + 2)
        return MarkerDetection(
            np.zeros(0, np.int32) if ids is None else ids.ravel().astype(np.int32), c, len(rejected), r
        )


def _side_line(gray: np.ndarray, a: np.ndarray, b: np.ndarray, reach: float) -> np.ndarray | None:
    """Sub-pixel edge points along side ``a → b``: a line ``(point, unit direction)`` or None."""
    length = float(np.hypot(*(b - a)))
    d = (b - a) / length
    normal = np.array([-d[1], d[0]])
    n = int(np.clip(length * 0.7, 4, 60))
    base = a + np.outer(np.linspace(0.15, 0.85, n) * length, d)  # keep away from the corners
    step = 0.25
    offs = np.arange(-1.5 * reach, 1.5 * reach + step / 2, step)
    pts = base[:, None, :] + offs[None, :, None] * normal
    prof = cv2.remap(gray, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32), cv2.INTER_LINEAR)
    g = np.abs(np.diff(prof.astype(np.float64), axis=1))  # gradient between samples k and k+1
    x = offs[:-1] + step / 2
    ok = g.max(axis=1) > 4.0 * step  # a real edge: >= 4 grey levels per pixel
    if ok.sum() < 3:
        return None
    rows = np.flatnonzero(ok)
    g = g[rows] - np.min(g[rows], axis=1, keepdims=True)
    off = x[np.argmax(g, axis=1)]
    for _ in range(4):  # gradient centroid in a window re-centred on the last estimate
        w = g * (np.abs(x[None, :] - off[:, None]) <= reach)
        off = (w * x).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-9)
    edge = base[rows] + off[:, None] * normal
    centre = edge.mean(axis=0)
    _, _, vt = np.linalg.svd(edge - centre)
    return np.concatenate([centre, vt[0]])


def refine_corners_lines(gray: np.ndarray, corners: np.ndarray, cells: int = 8) -> np.ndarray:
    """Refine marker corners by intersecting straight lines fitted to each side's edge.

    For every side, intensity profiles across the edge are sampled (bilinear,
    quarter-pixel steps) over its middle 70 %, the gradient peak of each
    profile is located to sub-pixel precision (centroid of the gradient in a
    window that is re-centred until it settles), a line is fitted (total
    least squares), and each corner becomes the intersection of its two sides.  Unlike corner-window methods this has no inward bias on the
    outer corner of a black square, so the marker's apparent size — hence
    its distance — is right.  A corner that would move by more than 0.4 cell
    keeps OpenCV's position.

    Parameters
    ----------
    gray : (H, W) uint8 image
    corners : (N, 4, 2) float32 pixels, TL, TR, BR, BL
    cells : int
        Cells across a marker including its black border (``markerSize + 2``);
        the profiles stay within ±0.45 cell of the edge so inner bits never count.

    Returns
    -------
    (N, 4, 2) float32 refined corners.
    """
    out = np.array(corners, dtype=np.float32, copy=True)
    img = np.ascontiguousarray(gray, dtype=np.float32)
    for m, quad in enumerate(np.asarray(corners, dtype=np.float64)):
        side = float(np.mean(np.hypot(*(np.roll(quad, -1, axis=0) - quad).T)))
        if side < 12:
            continue
        reach = float(np.clip(0.3 * side / cells, 1.0, 3.0))
        lines = [_side_line(img, quad[i], quad[(i + 1) % 4], reach) for i in range(4)]
        if any(line is None for line in lines):
            continue
        for i in range(4):
            p1, d1 = lines[i - 1][:2], lines[i - 1][2:]
            p2, d2 = lines[i][:2], lines[i][2:]
            A = np.column_stack([d1, -d2])
            if abs(np.linalg.det(A)) < 1e-6:
                break
            s, _ = np.linalg.solve(A, p2 - p1)
            c = p1 + s * d1
            if np.hypot(*(c - quad[i])) <= 0.4 * side / cells:
                out[m, i] = c
    return out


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
        RMS reprojection error of the four corners, pixels.
    ambiguous : bool
        ``ratio`` above the threshold: the other solution fits almost as well.
    ratio : float
        ``error / error_alt`` in [0, 1]; near 1 means ambiguous.
    T_alt : (4, 4) float64
        The other IPPE solution.
    error_alt : float
        Its RMS reprojection error, pixels.
    covariance : (6, 6) float64
        First-order covariance of ``[rvec, tvec]`` (rad, metres, optical frame)
        for independent corner noise of ``corner_sigma`` px:
        ``σ² (JᵀJ)⁻¹`` with ``J`` the projection Jacobian.  Face-on markers
        have a nearly singular tilt direction: there the figure is large and
        only a lower bound on the true spread.
    """

    id: int
    size: float
    T_cam_m: np.ndarray
    error: float
    ambiguous: bool
    ratio: float
    T_alt: np.ndarray
    error_alt: float
    covariance: np.ndarray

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
    ambiguity_threshold: float = 0.6,
    prior: np.ndarray | None = None,
    corner_sigma: float = 0.1,
) -> MarkerPose:
    """Pose of one square marker from its four corners (IPPE_SQUARE).

    Parameters
    ----------
    corners : (4, 2) float, pixels, TL, TR, BR, BL (in the image ``camera`` describes)
    size : float
        Marker side, metres.
    camera : CameraModel
        Intrinsics and distortion of that image (``camera.rectified()`` for rectified images).
    ambiguity_threshold : float
        ``error / error_alt`` above which the pose is flagged ambiguous.
    prior : (4, 4) float, optional
        Expected ``T_cam_m``; an ambiguous pose takes the solution closest to it in rotation.
    corner_sigma : float
        Corner noise, pixels, assumed for :attr:`MarkerPose.covariance`.
    """
    img = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    obj = marker_object_points(size)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, camera.K, camera.D, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if n < 1:
        raise MarkerError(f"marker {marker_id}: IPPE found no pose for corners {img.tolist()}")
    errs = np.asarray(errs, dtype=np.float64).ravel()
    Ts = [_rt_to_T(r, t) for r, t in zip(rvecs, tvecs)]
    order = np.argsort(errs[:n])
    best, alt = int(order[0]), int(order[-1])
    e_best, e_alt = float(errs[best]), float(errs[alt])
    if n < 2:
        ratio = 0.0
    else:
        ratio = e_best / e_alt if e_alt > 0 else 1.0
    ambiguous = ratio > ambiguity_threshold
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
        _covariance(obj, Ts[best], camera, corner_sigma),
    )


def _covariance(obj: np.ndarray, T: np.ndarray, camera: CameraModel, sigma: float) -> np.ndarray:
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    _, J = cv2.projectPoints(obj, rvec, T[:3, 3].copy(), camera.K, camera.D)
    J = J[:, :6]
    return sigma**2 * np.linalg.pinv(J.T @ J)


def estimate_poses(
    detection: MarkerDetection,
    sizes: float | Mapping[int, float],
    camera: CameraModel,
    *,
    ambiguity_threshold: float = 0.6,
    priors: Mapping[int, np.ndarray] | None = None,
    corner_sigma: float = 0.1,
) -> list[MarkerPose]:
    """Pose of every detected marker (the report's Listing 2, one ``T_cam_m`` per id).

    ``sizes`` is one side length for all markers or a mapping id → side
    (metres); markers whose id is not in the mapping get no pose.
    ``priors`` maps ids to expected ``T_cam_m`` (see :func:`estimate_pose`).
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
        out.append(
            estimate_pose(
                c,
                s,
                camera,
                marker_id=mid,
                ambiguity_threshold=ambiguity_threshold,
                prior=prior,
                corner_sigma=corner_sigma,
            )
        )
    return out


def camera_mount(recording, base_frame: str = "base_link", optical_frame: str | None = None) -> np.ndarray:
    """The static ``T_base_optical`` (4, 4) of a recording's camera, from its ``/tf_static``.

    ``optical_frame`` defaults to the frame of the recording's camera info
    (``camera_color_optical_frame``).  The report found this transform was
    needed before marker poses stopped "wandering" as the robot moved.
    """
    if optical_frame is None:
        try:
            optical_frame = recording.camera().frame_id
        except RecordingError:  # no camera_info topic: fall back to the RealSense name
            optical_frame = "camera_color_optical_frame"
    return np.asarray(recording.tf.lookup(base_frame, optical_frame), dtype=np.float64)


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
