"""How good is a map?  Scores of an estimated occupancy grid against the true one.

All maps are (H, W) int8 in the −1 / 0 / 100 convention on the same grid.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..core.errors import MapError
from ..io.types import ScanStream
from .grid import GridSpec


@dataclass(frozen=True)
class MapScore:
    """Map quality against ground truth.

    Attributes
    ----------
    occupied_precision : float
        Share of the map's occupied cells that lie within ``tolerance_cells``
        (chessboard distance) of a truly occupied cell.
    occupied_recall : float
        Share of the truly occupied *surface* cells — those with a truly free
        4-neighbour, i.e. facing the room — that have a mapped occupied cell
        within the tolerance.  The back of a wall or of a cabinet standing
        against one cannot be seen and is not asked for.
    occupied_recall_all : float
        The same over every truly occupied cell.
    free_iou : float
        |mapped free ∩ true free| / |mapped free ∪ true free|.
    unknown_fraction : float
        Share of the truly free cells (the room) that the map leaves unknown.
    n_occupied, n_true_occupied, n_true_surface, n_free, n_true_free : int
    tolerance_cells : float
    """

    occupied_precision: float
    occupied_recall: float
    occupied_recall_all: float
    free_iou: float
    unknown_fraction: float
    n_occupied: int
    n_true_occupied: int
    n_true_surface: int
    n_free: int
    n_true_free: int
    tolerance_cells: float = 1.0

    def as_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        return (
            f"occupied precision {self.occupied_precision:.3f}, recall {self.occupied_recall:.3f} "
            f"(±{self.tolerance_cells:g} cell), free IoU {self.free_iou:.3f}, "
            f"unknown {100 * self.unknown_fraction:.1f} % of the room"
        )


def _ratio(a: int, b: int) -> float:
    return float(a) / float(b) if b else float("nan")


def score_map(estimate: np.ndarray, truth: np.ndarray, tolerance_cells: float = 1.0) -> MapScore:
    """Score ``estimate`` against ``truth`` (both (H, W) −1/0/100 on the same grid).

    Distances use a chessboard distance transform, so "within one cell" means
    the cell itself or one of its 8 neighbours.

    Examples
    --------
    >>> truth = np.full((5, 5), 0, np.int8); truth[2, :] = 100
    >>> est = np.full((5, 5), -1, np.int8); est[3, :4] = 100; est[0, 0] = 0
    >>> s = score_map(est, truth)
    >>> round(s.occupied_precision, 3), round(s.occupied_recall, 3)
    (1.0, 1.0)
    """
    from scipy import ndimage  # scipy: slow to import

    est = np.asarray(estimate)
    tru = np.asarray(truth)
    if est.shape != tru.shape:
        raise MapError(f"maps differ in shape: estimate {est.shape}, truth {tru.shape}")
    e_occ, t_occ = est == 100, tru == 100
    e_free, t_free = est == 0, tru == 0

    def dist_to(mask: np.ndarray) -> np.ndarray:
        if not mask.any():
            return np.full(mask.shape, np.inf)
        return ndimage.distance_transform_cdt(~mask, metric="chessboard").astype(float)

    near_true = dist_to(t_occ) <= tolerance_cells
    near_est = dist_to(e_occ) <= tolerance_cells
    cross = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
    surface = t_occ & ndimage.binary_dilation(t_free, structure=cross)
    return MapScore(
        occupied_precision=_ratio(int((e_occ & near_true).sum()), int(e_occ.sum())),
        occupied_recall=_ratio(int((surface & near_est).sum()), int(surface.sum())),
        occupied_recall_all=_ratio(int((t_occ & near_est).sum()), int(t_occ.sum())),
        free_iou=_ratio(int((e_free & t_free).sum()), int((e_free | t_free).sum())),
        unknown_fraction=_ratio(int((t_free & (est == -1)).sum()), int(t_free.sum())),
        n_occupied=int(e_occ.sum()),
        n_true_occupied=int(t_occ.sum()),
        n_true_surface=int(surface.sum()),
        n_free=int(e_free.sum()),
        n_true_free=int(t_free.sum()),
        tolerance_cells=float(tolerance_cells),
    )


def endpoint_hit_fraction(
    occupancy: np.ndarray, spec: GridSpec, scans: ScanStream, poses: np.ndarray
) -> float:
    """Share of beam end points that fall on an occupied cell of the map.

    A self-consistency score for real data without a true map: in a good map
    the walls are where the laser sees them.

    Parameters
    ----------
    occupancy : (H, W) int8
    spec : GridSpec
    scans : ScanStream
        ``N`` scans: ranges ``(N, B)`` in metres, angles ``(B,)`` in radians in the
        laser frame; only returns with ``range_min <= r < range_max`` count.
    poses : (N, 3) float
        Laser poses ``[x, y, yaw]`` in the map frame (rows with NaN are left out).
    """
    r = np.asarray(scans.ranges, dtype=float)
    p = np.asarray(poses, dtype=float)
    ok_pose = np.isfinite(p).all(axis=1)
    r, p = r[ok_pose], p[ok_pose]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(r) & (r > 0) & (r >= scans.range_min) & (r < scans.range_max)
    th = p[:, 2:3] + np.asarray(scans.angles, dtype=float)[None, :]
    xy = np.stack([p[:, 0:1] + r * np.cos(th), p[:, 1:2] + r * np.sin(th)], axis=-1)[valid]
    if len(xy) == 0:
        raise MapError("endpoint_hit_fraction: no valid beam end point")
    cells = spec.world_to_cell(xy)
    inside = spec.inside(cells)
    occ = np.zeros(len(xy), dtype=bool)
    occ[inside] = np.asarray(occupancy)[cells[inside, 1], cells[inside, 0]] == 100
    return float(occ.mean())
