"""A registration target prepared once: points, KD-tree and normals; and initial-guess parsing."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ..core import geometry as geo
from .scan import normals_from_beams, normals_pca

__all__ = ["ICPTarget", "as_transform"]


class ICPTarget:
    """A target point set prepared for repeated registration: its KD-tree and normals.

    Parameters
    ----------
    points : (M, 2) float
        Target points (metres, target frame).
    normals : (M, 2) float, optional
        Unit normals; computed on first use when not given.
    normal_ok : (M,) bool, optional
        Which normals are usable (default: all given ones).
    ordered : bool
        The points are in beam order (one scan): normals from neighbouring
        beams instead of a PCA over KD-tree neighbours.
    viewpoint : (2,) float or None
        Sensor position the normals face (only their line matters for PL-ICP).
    """

    def __init__(
        self,
        points: ArrayLike,
        *,
        normals: ArrayLike | None = None,
        normal_ok: ArrayLike | None = None,
        ordered: bool = False,
        viewpoint: ArrayLike | None = None,
    ) -> None:
        self.points = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        self.tree = cKDTree(self.points, balanced_tree=False, compact_nodes=False)
        self.ordered = ordered
        self.viewpoint = viewpoint
        self._normals: np.ndarray | None = None
        self._normal_ok: np.ndarray | None = None
        self._all_ok: bool | None = None
        if normals is not None:
            self._normals = np.asarray(normals, dtype=float).reshape(-1, 2)
            if len(self._normals) != len(self.points):
                raise ValueError(f"{len(self._normals)} normals for {len(self.points)} target points")
            self._normal_ok = (
                np.ones(len(self.points), bool) if normal_ok is None else np.asarray(normal_ok, bool)
            )

    def __len__(self) -> int:
        return len(self.points)

    @property
    def all_normals_ok(self) -> bool:
        """Every normal is usable (set once the normals exist)."""
        if self._normal_ok is None:
            return False
        if self._all_ok is None:
            self._all_ok = bool(self._normal_ok.all())
        return self._all_ok

    def normals(
        self, k: int = 7, radius: float = 0.5, flatness: float = 0.3
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(normals (M, 2), ok (M,))``, computed once (with the first arguments given) and cached."""
        if self._normals is None:
            if len(self.points) < 3:
                self._normals, self._normal_ok = (
                    np.zeros((len(self.points), 2)),
                    np.zeros(len(self.points), bool),
                )
            elif self.ordered:
                self._normals, self._normal_ok = normals_from_beams(
                    self.points,
                    window=max(1, (k - 1) // 2),
                    max_gap=radius,
                    viewpoint=self.viewpoint,
                    max_flatness=flatness,
                )
            else:
                self._normals, self._normal_ok = normals_pca(
                    self.points,
                    k,
                    radius=radius,
                    tree=self.tree,
                    viewpoint=self.viewpoint,
                    max_flatness=flatness,
                )
        return self._normals, self._normal_ok


def as_transform(init: ArrayLike | None) -> np.ndarray:
    """An initial guess as a 3×3 SE(2) matrix: ``None`` (identity), a pose ``[x, y, yaw]`` or a 3×3."""
    if init is None:
        return np.eye(3)
    a = np.asarray(init, dtype=float)
    if a.shape == (3,):
        return geo.se2_to_matrix(a)
    if a.shape == (3, 3):
        return a.copy()
    raise ValueError(f"init must be None, a pose (3,) or a 3x3 matrix, got shape {a.shape}")
