"""Aligning an estimate to a reference before measuring it.

An estimate lives in its own frame (``odom``), the reference in ``map``; the
absolute trajectory error only means something after the best rigid (or
similarity) transform between the two has been removed.  Umeyama (1991) gives
that transform in closed form from the paired positions.

Kinds
-----
``"se3"``   rotation + translation in 3D (evo's default ``--align``)
``"sim3"``  with a scale factor too (monocular estimates; evo ``--align --correct_scale``)
``"se2"``   rotation about z + translation in x, y only (planar robots)
``"first"`` the first estimated pose moved onto the first reference pose (evo ``--align_origin``)
``"none"``  the estimate as it is
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import geometry as geo
from ..core.errors import TrajectoryError
from ..core.trajectory import Trajectory

KINDS = ("se3", "sim3", "se2", "first", "none")


def umeyama(
    x: np.ndarray, y: np.ndarray, *, with_scale: bool = False
) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares ``R, t, s`` with ``y ≈ s R x + t`` (Umeyama 1991).

    Parameters
    ----------
    x, y : (N, d) float
        Paired points (``d`` = 2 or 3), same units.
    with_scale : bool
        Estimate the scale ``s`` too (else ``s = 1``).

    Returns
    -------
    R : (d, d) rotation, t : (d,), s : float

    Raises
    ------
    TrajectoryError
        Fewer than two points or all points collinear/identical (the rotation
        is not determined).

    Examples
    --------
    >>> x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> R = geo.rot2(0.5)
    >>> Rf, t, s = umeyama(x, x @ R.T + [1.0, -2.0])
    >>> bool(np.allclose(Rf, R)), t.round(9).tolist(), s
    (True, [1.0, -2.0], 1.0)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 2:
        raise TrajectoryError(f"umeyama: point sets of shapes {x.shape} and {y.shape} differ")
    n, d = x.shape
    if n < 2:
        raise TrajectoryError(f"umeyama: {n} point pairs, at least 2 needed")
    mx, my = x.mean(0), y.mean(0)
    xc, yc = x - mx, y - my
    sigma_x = (xc**2).sum() / n
    cov = yc.T @ xc / n
    U, D, Vt = np.linalg.svd(cov)
    if np.count_nonzero(D > np.finfo(float).eps * max(1.0, D.max(initial=0.0))) < d - 1:
        raise TrajectoryError("umeyama: degenerate point configuration (all points on one spot or line)")
    S = np.eye(d)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[-1, -1] = -1.0
    R = U @ S @ Vt
    s = float(np.trace(np.diag(D) @ S) / sigma_x) if with_scale else 1.0
    t = my - s * R @ mx
    return R, t, s


@dataclass(frozen=True)
class Alignment:
    """A similarity transform ``p_ref = scale * R @ p_est + t`` applied to an estimate.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    R : (3, 3) float
    t : (3,) float, metres
    scale : float
    n_poses : int
        Number of pose pairs the transform was fitted on.
    """

    kind: str
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0
    n_poses: int = 0

    @property
    def matrix(self) -> np.ndarray:
        """``(4, 4)`` transform (scale folded into the rotation block)."""
        T = np.eye(4)
        T[:3, :3] = self.scale * self.R
        T[:3, 3] = self.t
        return T

    def apply(self, traj: Trajectory) -> Trajectory:
        """The trajectory moved by this transform (orientations rotated by ``R``)."""
        pos = self.scale * traj.positions @ self.R.T + self.t
        quat = geo.quat_multiply(geo.matrix_to_quat(self.R), traj.quaternions)
        quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        return Trajectory(
            traj.stamps, pos, quat, traj.frame_id, traj.child_frame_id, traj.name, dict(traj.meta)
        )

    def to_dict(self) -> dict:
        yaw = float(np.arctan2(self.R[1, 0], self.R[0, 0]))
        return {
            "kind": self.kind,
            "scale": self.scale,
            "translation": [float(v) for v in self.t],
            "yaw_deg": float(np.degrees(yaw)),
            "n_poses": self.n_poses,
        }


def fit_alignment(est: Trajectory, ref: Trajectory, kind: str = "se3", *, n: int | None = None) -> Alignment:
    """Fit the ``kind`` alignment taking paired ``est`` poses onto ``ref`` poses.

    Parameters
    ----------
    est, ref : Trajectory
        Already associated: pose ``k`` of one pairs with pose ``k`` of the other.
    kind : str
        One of :data:`KINDS`.
    n : int, optional
        Fit on the first ``n`` pairs only (default: all).
    """
    if kind not in KINDS:
        raise TrajectoryError(f"unknown alignment {kind!r}; use one of {KINDS}")
    if len(est) != len(ref):
        raise TrajectoryError(f"alignment needs paired poses, got {len(est)} and {len(ref)}")
    m = len(est) if n is None else max(1, min(int(n), len(est)))
    pe, pr = est.positions[:m], ref.positions[:m]
    if kind == "none":
        return Alignment("none", n_poses=0)
    if kind == "first":
        T = ref.matrices[0] @ geo.invert_transform(est.matrices[0])
        return Alignment("first", T[:3, :3], T[:3, 3], 1.0, 1)
    if kind == "se2":
        R2, t2, _ = umeyama(pe[:, :2], pr[:, :2])
        R = np.eye(3)
        R[:2, :2] = R2
        return Alignment("se2", R, np.array([t2[0], t2[1], 0.0]), 1.0, m)
    R, t, s = umeyama(pe, pr, with_scale=(kind == "sim3"))
    return Alignment(kind, R, t, s, m)
