"""A marker map (id → ``T_map_m``) and how far it is from the true layout.

The frame of an estimated map is arbitrary (the first marker's, or the first
camera pose's), so it is compared with the truth only after the rigid
transform that best moves it onto the true layout has been removed: SE(3)
Umeyama over the marker *centres* (no scale: the marker size fixes it).  The
orientation error of a marker is then the angle of
``R_true⁻¹ · R_align · R_est``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..aruco import marker_object_points
from ..core.errors import MarkerError, TrajectoryError
from ..core.geometry import make_transform, rotation_angle
from ..evaluation import umeyama


@dataclass
class MarkerMap:
    """Poses of markers in one frame.

    Attributes
    ----------
    ids : (K,) int
    T : (K, 4, 4) float — ``T_map_m`` of each id (marker frame → map, metres)
    size : float — marker side, metres
    dictionary : str
    root : int — id whose pose fixed the frame (-1: none)
    frame_id : str
    method : str — what produced it
    info : dict — statistics of the mapper
    """

    ids: np.ndarray
    T: np.ndarray
    size: float
    dictionary: str = ""
    root: int = -1
    frame_id: str = "map"
    method: str = ""
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.ids = np.asarray(self.ids, dtype=int).ravel()
        self.T = np.asarray(self.T, dtype=float).reshape(len(self.ids), 4, 4)

    def __len__(self) -> int:
        return len(self.ids)

    def __contains__(self, marker_id: int) -> bool:
        return bool(np.any(self.ids == int(marker_id)))

    def pose(self, marker_id: int) -> np.ndarray:
        """(4, 4) ``T_map_m`` of one id; :class:`MarkerError` if it is not in the map."""
        hit = np.flatnonzero(self.ids == int(marker_id))
        if hit.size == 0:
            raise MarkerError(f"marker {marker_id} is not in the map (ids {self.ids.tolist()})")
        return self.T[hit[0]]

    def as_dict(self) -> dict[int, np.ndarray]:
        return {int(i): T for i, T in zip(self.ids, self.T)}

    @property
    def centres(self) -> np.ndarray:
        """(K, 3) marker centres in the map frame, metres."""
        return self.T[:, :3, 3]

    def corners(self) -> np.ndarray:
        """(K, 4, 3) corners TL TR BR BL in the map frame, metres."""
        obj = marker_object_points(self.size)
        return np.einsum("kij,nj->kni", self.T[:, :3, :3], obj) + self.T[:, None, :3, 3]

    def sorted(self) -> MarkerMap:
        order = np.argsort(self.ids, kind="stable")
        return MarkerMap(
            self.ids[order], self.T[order], self.size, self.dictionary, self.root, self.frame_id,
            self.method, dict(self.info),
        )  # fmt: skip

    def transformed(self, T_new_map: np.ndarray, frame_id: str | None = None) -> MarkerMap:
        """The same map expressed in another frame: ``T_new_m = T_new_map · T_map_m``."""
        return MarkerMap(
            self.ids, np.asarray(T_new_map) @ self.T, self.size, self.dictionary, self.root,
            frame_id or self.frame_id, self.method, dict(self.info),
        )  # fmt: skip


@dataclass(frozen=True)
class MapAccuracy:
    """Errors of an estimated map after the best rigid alignment to the truth.

    Attributes
    ----------
    ids : (K,) int — markers in both maps
    position : (K,) float, metres — centre error of each marker
    rotation : (K,) float, degrees — orientation error of each marker
    T_true_est : (4, 4) — the alignment applied to the estimate
    """

    ids: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    T_true_est: np.ndarray

    @property
    def position_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.position**2)))

    @property
    def rotation_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.rotation**2)))

    @property
    def position_max(self) -> float:
        return float(self.position.max())

    def to_dict(self) -> dict:
        return {
            "markers": len(self.ids),
            "position_rmse_m": self.position_rmse,
            "position_max_m": self.position_max,
            "rotation_rmse_deg": self.rotation_rmse,
            "rotation_max_deg": float(self.rotation.max()),
        }


def true_map(world, dictionary: str | None = None) -> MarkerMap:
    """The true layout of a :class:`~lego_slam.sim.world.World` as a :class:`MarkerMap` (frame ``map``)."""
    specs = [m for m in world.markers if dictionary is None or m.dictionary == dictionary]
    if not specs:
        raise MarkerError(f"world {getattr(world, 'name', '')!r} has no markers")
    return MarkerMap(
        [m.id for m in specs], np.array([m.T_map_marker for m in specs]), specs[0].size,
        specs[0].dictionary, frame_id="map", method="truth",
    )  # fmt: skip


def map_error(estimate: MarkerMap, truth: MarkerMap) -> MapAccuracy:
    """Align ``estimate`` onto ``truth`` (SE(3) Umeyama over common marker centres) and measure it.

    Raises
    ------
    MarkerError
        Fewer than three markers in common (the alignment is not determined).
    """
    common, ie, it = np.intersect1d(estimate.ids, truth.ids, return_indices=True)
    if len(common) < 3:
        raise MarkerError(
            f"map_error: {len(common)} markers in common with the truth, at least 3 needed "
            f"(estimate ids {estimate.ids.tolist()})"
        )
    Te, Tt = estimate.T[ie], truth.T[it]
    try:
        R, t, _ = umeyama(Te[:, :3, 3], Tt[:, :3, 3])
    except TrajectoryError:  # centres on one line (one wall): add a point in front of each marker
        front = np.array([0.0, 0.0, estimate.size, 1.0])
        pe = np.vstack([Te[:, :3, 3], (Te @ front)[:, :3]])
        pt = np.vstack([Tt[:, :3, 3], (Tt @ front)[:, :3]])
        R, t, _ = umeyama(pe, pt)
    A = make_transform(R, t)
    Ta = A @ Te
    pos = np.linalg.norm(Ta[:, :3, 3] - Tt[:, :3, 3], axis=1)
    rot = np.degrees(rotation_angle(np.swapaxes(Tt[:, :3, :3], 1, 2) @ Ta[:, :3, :3]))
    return MapAccuracy(common, pos, np.atleast_1d(rot), A)
