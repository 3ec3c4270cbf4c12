"""Marker observations: every detected marker of every frame, kept (the input of all mappers).

One :class:`Observations` holds, for ``M`` sightings over ``F`` frames, the
frame index, the marker id, the four corners (pixels, in the *raw*,
distorted image) and the single-marker IPPE pose ``T_cam_m`` of
:func:`lego_slam.aruco.estimate_pose` with its ambiguity flag.  The report's
baseline uses only the poses; the bundle adjustment uses only the corners.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..aruco import MarkerDetector, camera_mount, estimate_pose
from ..camera import CameraModel
from ..core.errors import MarkerError
from ..io.frames import base_frame as tf_base_frame


@dataclass
class Observations:
    """Marker sightings of a sequence of frames.

    Attributes
    ----------
    stamps : (F,) float, seconds — one per frame, with or without markers
    frame : (M,) int — frame index of each sighting
    ids : (M,) int — marker id
    corners : (M, 4, 2) float64, pixels, TL TR BR BL (raw image)
    T_cam_m : (M, 4, 4) float64 — IPPE pose of the marker in the optical frame
    error : (M,) float, pixels — RMS corner reprojection error of that pose
    ambiguous : (M,) bool — IPPE's two solutions fit almost equally well
    camera : CameraModel
    size : float — marker side, metres
    dictionary : str
    source : str — where they came from (file name), for messages
    T_base_cam : (4, 4) float — static ``base → optical`` mount (identity if unknown)
    """

    stamps: np.ndarray
    frame: np.ndarray
    ids: np.ndarray
    corners: np.ndarray
    T_cam_m: np.ndarray
    error: np.ndarray
    ambiguous: np.ndarray
    camera: CameraModel
    size: float
    dictionary: str = ""
    source: str = "observations"
    T_base_cam: np.ndarray = field(default_factory=lambda: np.eye(4))
    _norm: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def n_frames(self) -> int:
        return len(self.stamps)

    @property
    def marker_ids(self) -> np.ndarray:
        """(K,) sorted distinct ids."""
        return np.unique(self.ids)

    def in_frame(self, f: int) -> np.ndarray:
        """Indices of the sightings of frame ``f``."""
        return np.flatnonzero(self.frame == f)

    def normalized(self) -> np.ndarray:
        """(M, 4, 2) undistorted corners in normalised image coordinates (``x/z, y/z``), cached."""
        if self._norm is None:
            if len(self):
                pts = self.corners.reshape(-1, 1, 2).astype(np.float64)
                crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-10)
                und = cv2.undistortPoints(pts, self.camera.K, self.camera.D, None, None, None, crit)
                self._norm = und.reshape(-1, 4, 2)
            else:
                self._norm = np.zeros((0, 4, 2))
        return self._norm

    def subset(self, frames: np.ndarray) -> Observations:
        """Only the given frames (indices, renumbered 0..len-1), e.g. every third one."""
        frames = np.asarray(frames, dtype=int)
        remap = -np.ones(self.n_frames, dtype=int)
        remap[frames] = np.arange(len(frames))
        keep = remap[self.frame] >= 0
        return Observations(
            self.stamps[frames],
            remap[self.frame[keep]],
            self.ids[keep],
            self.corners[keep],
            self.T_cam_m[keep],
            self.error[keep],
            self.ambiguous[keep],
            self.camera,
            self.size,
            self.dictionary,
            self.source,
            self.T_base_cam,
        )

    def without(self, marker_ids: Iterable[int]) -> Observations:
        """The sightings of all other ids."""
        keep = ~np.isin(self.ids, list(marker_ids))
        out = Observations(
            self.stamps, self.frame[keep], self.ids[keep], self.corners[keep], self.T_cam_m[keep],
            self.error[keep], self.ambiguous[keep], self.camera, self.size, self.dictionary,
            self.source, self.T_base_cam,
        )  # fmt: skip
        return out

    def require_markers(self) -> None:
        """Raise :class:`MarkerError` unless at least two distinct markers were seen."""
        if len(self) == 0:
            raise MarkerError(
                f"{self.source}: no {self.dictionary or 'ArUco'} marker detected in any of "
                f"{self.n_frames} frames (wrong dictionary, or no marker in view?)"
            )
        ids = self.marker_ids
        if len(ids) < 2:
            raise MarkerError(
                f"{self.source}: only marker {int(ids[0])} was seen ({len(self)} sightings); "
                "a marker map needs at least two markers seen together"
            )


def observe_frames(
    frames: Iterable[tuple[float, np.ndarray]],
    camera: CameraModel,
    size: float,
    detector: MarkerDetector | None = None,
    *,
    source: str = "frames",
    T_base_cam: np.ndarray | None = None,
) -> Observations:
    """Detect the markers of every ``(stamp, image)`` and estimate each one's pose.

    Parameters
    ----------
    frames : iterable of (float seconds, (H, W[, 3]) uint8 image)
    camera : CameraModel of the raw images
    size : float, metres — side of every marker
    detector : MarkerDetector, default ``MarkerDetector("DICT_4X4_100")``
    source : str — where the frames came from, for messages
    T_base_cam : (4, 4) float, optional — static ``base → optical`` mount (default identity)
    """
    detector = detector or MarkerDetector("DICT_4X4_100")
    stamps, fr, mid, cor, T, err, amb = [], [], [], [], [], [], []
    for f, (stamp, image) in enumerate(frames):
        stamps.append(float(stamp))
        det = detector.detect(image)
        for i, c in zip(det.ids.tolist(), det.corners):
            p = estimate_pose(c, size, camera, marker_id=i)
            fr.append(f)
            mid.append(i)
            cor.append(c)
            T.append(p.T_cam_m)
            err.append(p.error)
            amb.append(p.ambiguous)
    m = len(mid)
    return Observations(
        np.array(stamps, dtype=float),
        np.array(fr, dtype=int),
        np.array(mid, dtype=int),
        np.array(cor, dtype=np.float64).reshape(m, 4, 2),
        np.array(T, dtype=np.float64).reshape(m, 4, 4),
        np.array(err, dtype=float),
        np.array(amb, dtype=bool),
        camera,
        float(size),
        detector.dictionary_name,
        source,
        np.eye(4) if T_base_cam is None else np.asarray(T_base_cam, dtype=float),
    )


@dataclass(frozen=True)
class RecordingCamera:
    """A recording's camera: its images, their camera model and where it sits on the robot.

    Attributes
    ----------
    images : ImageStream
    camera : CameraModel — from the camera info
    T_base_cam : (4, 4) float or None — static ``base → optical`` mount; None for a recording without TF
    base_frame : str or None — the robot's base frame the mount is in
    note : str or None — a sentence for the user when the mount is taken as identity
    """

    images: object
    camera: CameraModel
    T_base_cam: np.ndarray | None
    base_frame: str | None = None
    note: str | None = None


def recording_camera(
    recording,
    image_topic: str | None = None,
    info_topic: str | None = None,
    base_frame: str | None = None,
) -> RecordingCamera:
    """The images, camera model and mount of a recording's camera.

    Parameters
    ----------
    recording : Recording
    image_topic : str, optional — ``--image-topic`` (default: the only camera)
    info_topic : str, optional — ``--camera-info-topic`` (default: the one beside the images, or the only one)
    base_frame : str, optional — ``--base-frame`` (default: found in the TF tree)

    Raises
    ------
    RecordingError
        No such topic, several cameras (the message lists them), or a TF tree
        without a static chain from the base frame to the camera's optical
        frame (the message names both).  A recording without any TF gets the
        identity mount and a ``note``.
    """
    images = recording.image(image_topic)
    info = recording.camera(info_topic, image=images.topic)
    camera = CameraModel.from_camera_info(info)
    optical = info.frame_id or images.frame_id
    if len(recording.tf) == 0 and base_frame is None:
        note = (
            f"{recording.path.name} has no TF: the camera frame {optical or '(unnamed)'!r} is taken as the "
            "robot's base frame (mount = identity)"
        )
        return RecordingCamera(images, camera, None, None, note)
    mount = camera_mount(recording, base_frame, optical)
    return RecordingCamera(images, camera, mount, tf_base_frame(recording.tf, base_frame))


def observe_recording(
    recording,
    size: float,
    dictionary: str = "DICT_4X4_100",
    *,
    step: int = 1,
    camera: RecordingCamera | None = None,
    progress: bool = False,
) -> Observations:
    """:func:`observe_frames` over a recording's colour images (every ``step``-th frame).

    ``camera`` is :func:`recording_camera`'s choice of images, camera model
    and mount (default: ``recording_camera(recording)``, the only camera and
    the base frame of the TF tree; the identity mount for a recording without TF).
    """
    camera = camera or recording_camera(recording)
    stream = camera.images
    frames = stream.frames(range(0, len(stream), max(1, int(step))))
    if progress:
        from tqdm.auto import tqdm  # optional progress bar: slow to import

        frames = tqdm(frames, total=len(range(0, len(stream), max(1, int(step)))), desc="markers")
    detector = MarkerDetector(dictionary)
    return observe_frames(
        frames, camera.camera, size, detector, source=str(recording.path), T_base_cam=camera.T_base_cam
    )
