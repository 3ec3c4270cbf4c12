"""Marker observations collected one image at a time, for the live ``aruco_slam`` node.

:class:`ObservationLog` detects the markers of each incoming image with
:func:`lego_slam.marker_slam.observe_frames` (one frame per call; detection
and the per-marker IPPE pose depend on that frame only) and concatenates the
results into one :class:`~lego_slam.marker_slam.Observations`, equal to what
:func:`~lego_slam.marker_slam.observe_recording` gives offline on the same
frames.  The mapper (:func:`lego_slam.marker_slam.build_marker_map`) then runs on
it unchanged, and :meth:`ObservationLog.locate_last` localises the newest
frame against the current map.

No ROS import here.
"""

from __future__ import annotations

import numpy as np

from ..aruco import MarkerDetector
from ..camera import CameraModel
from ..marker_slam import MarkerMap, Observations, localize, observe_frames

__all__ = ["ObservationLog", "concat_observations"]


def concat_observations(parts: list[Observations], template: Observations) -> Observations:
    """One :class:`Observations` from consecutive parts (frame indices renumbered in order)."""
    if not parts:
        parts = [template]
    offsets = np.cumsum([0] + [p.n_frames for p in parts[:-1]])
    return Observations(
        np.concatenate([p.stamps for p in parts]).astype(float),
        np.concatenate([p.frame + o for p, o in zip(parts, offsets)]).astype(int),
        np.concatenate([p.ids for p in parts]).astype(int),
        np.concatenate([p.corners for p in parts]).reshape(-1, 4, 2),
        np.concatenate([p.T_cam_m for p in parts]).reshape(-1, 4, 4),
        np.concatenate([p.error for p in parts]).astype(float),
        np.concatenate([p.ambiguous for p in parts]).astype(bool),
        template.camera,
        template.size,
        template.dictionary,
        template.source,
        template.T_base_cam,
    )


class ObservationLog:
    """Observations of the frames seen so far.

    Parameters
    ----------
    camera : CameraModel — of the raw images
    size : float, metres — marker side
    dictionary : str — ArUco dictionary
    T_base_cam : (4, 4), optional — ``base_link → optical`` mount
    source : str — named in error messages
    """

    def __init__(
        self,
        camera: CameraModel,
        size: float,
        dictionary: str = "DICT_4X4_100",
        T_base_cam: np.ndarray | None = None,
        source: str = "live camera",
    ) -> None:
        self.camera = camera
        self.size = float(size)
        self.detector = MarkerDetector(dictionary)
        self.T_base_cam = np.eye(4) if T_base_cam is None else np.asarray(T_base_cam, dtype=float)
        self.source = source
        self.parts: list[Observations] = []
        self._empty = observe_frames(
            [], camera, size, self.detector, source=source, T_base_cam=self.T_base_cam
        )

    @property
    def n_frames(self) -> int:
        return len(self.parts)

    def add(self, stamp: float, image: np.ndarray) -> Observations:
        """Detect the markers of one image (BGR uint8); returns that frame's observations."""
        one = observe_frames([(stamp, image)], self.camera, self.size, self.detector, source=self.source,
                             T_base_cam=self.T_base_cam)  # fmt: skip
        self.parts.append(one)
        return one

    def observations(self, n_frames: int | None = None) -> Observations:
        """All frames so far (or the first ``n_frames``) as one :class:`Observations`."""
        parts = self.parts if n_frames is None else self.parts[:n_frames]
        return concat_observations(parts, self._empty)

    def locate_last(self, marker_map: MarkerMap) -> np.ndarray | None:
        """``T_map_cam`` (4, 4) of the newest frame against ``marker_map``, or None (not enough markers).

        In the map's frame, ``marker_map.frame_id`` (``marker_map``, z up).
        """
        if not self.parts or len(self.parts[-1]) == 0:
            return None
        loc = localize(self.parts[-1], marker_map, track=False)
        return loc.T_map_cam[0] if loc.located[0] else None
