"""A marker map (id → ``T_map_m``), its frame, and how far it is from the true layout.

The frame
---------
Every marker map, and every camera or robot pose located in one, is in the
frame named :data:`MARKER_MAP_FRAME` (``"marker_map"``), z up (REP 103).
An estimated map builds it on its *root* marker (the first one seen):

* origin: the root marker's centre;
* z: the map's vertical — ``up``, given in the root marker's own axes
  (:data:`WALL_UP`, its y axis, for a marker upright on a wall);
* x: the root marker's x axis made horizontal (``x − (x·z) z``, normalised);
* y = z × x (for a wall marker: into the wall).

The mappers work in the root marker's own frame (x right along the marker,
y up its face, z out of the wall) and convert once, at the end, with the
fixed rotation ``T_mm_root`` of :func:`root_to_marker_map`:
``T_mm_X = T_mm_root · T_root_X`` for markers and cameras alike.  For a wall
marker (``up = (0, 1, 0)``) its rows are ``x = (1, 0, 0)``, ``y = (0, 0, −1)``,
``z = (0, 1, 0)``.  The true layout of a world (:func:`true_map`) is in the
world's frame, already z up, under the same name.

Accuracy
--------
Where an estimated map starts (its root marker) is arbitrary, so it is
compared with the truth only after the rigid transform that best moves it
onto the true layout has been removed: SE(3) Umeyama over the marker
*centres* (no scale: the marker size fixes it).  The orientation error of a
marker is then the angle of ``R_true⁻¹ · R_align · R_est``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..aruco import marker_object_points
from ..core.errors import MarkerError, TrajectoryError
from ..core.geometry import make_transform, rotation_angle
from ..evaluation import umeyama

#: the one name of the frame of every marker map and of the poses located in it
MARKER_MAP_FRAME = "marker_map"

#: the vertical in the axes of a marker upright on a wall: its y axis (up along its face)
WALL_UP = (0.0, 1.0, 0.0)


def root_to_marker_map(up=WALL_UP) -> np.ndarray:
    """(4, 4) ``T_mm_root``: the root marker's frame → the z-up :data:`MARKER_MAP_FRAME` built on it.

    A pure rotation (the origin stays at the root marker's centre): its rows are
    the marker-map axes in the root marker's axes — ``z = up / |up|``, ``x`` the root
    marker's x axis made horizontal, ``y = z × x`` (see the module docstring).

    Parameters
    ----------
    up : (3,) float — the map's vertical in the root marker's axes (default :data:`WALL_UP`)

    Raises
    ------
    MarkerError
        ``up`` is zero or not finite.
    """
    z = np.asarray(up, dtype=float).reshape(3)
    n = float(np.linalg.norm(z))
    if not np.isfinite(n) or n < 1e-12:
        raise MarkerError(f"the map's vertical must be a non-zero 3-vector, got {up!r}")
    z = z / n
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:  # up along the marker's x axis (a marker turned on its side): its y
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.vstack([x, np.cross(z, x), z])
    return T


def marker_map_frame(T_x_root: np.ndarray, up=WALL_UP) -> np.ndarray:
    """(4, 4) ``T_x_mm``: where the marker-map frame built on a root marker at ``T_x_root`` lies in frame x.

    E.g. with the true pose of a map's root marker in the world, the map's frame in the
    world (the map then needs no alignment beyond its own errors):
    ``T_world_mm = marker_map_frame(truth.pose(mm.root))``.

    Parameters
    ----------
    T_x_root : (4, 4) — the root marker's pose in frame x
    up : (3,) — the vertical in the root marker's axes (default :data:`WALL_UP`)
    """
    return np.asarray(T_x_root, dtype=float) @ root_to_marker_map(up).T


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
    frame_id : str — :data:`MARKER_MAP_FRAME`, z up (see the module docstring)
    method : str — what produced it
    info : dict — statistics of the mapper
    """

    ids: np.ndarray
    T: np.ndarray
    size: float
    dictionary: str = ""
    root: int = -1
    frame_id: str = MARKER_MAP_FRAME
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
    """The true layout of a :class:`~lego_slam.sim.world.World` as a :class:`MarkerMap`.

    In the world's frame (z up), named :data:`MARKER_MAP_FRAME` as every marker map.
    """
    specs = [m for m in world.markers if dictionary is None or m.dictionary == dictionary]
    if not specs:
        raise MarkerError(f"world {getattr(world, 'name', '')!r} has no markers")
    return MarkerMap(
        [m.id for m in specs], np.array([m.T_map_marker for m in specs]), specs[0].size,
        specs[0].dictionary, frame_id=MARKER_MAP_FRAME, method="truth",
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
