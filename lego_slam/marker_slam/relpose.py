"""Relative-pose prior of the bundle adjustment: the robot's own motion between keyframes.

A mixin of :class:`.bundle._Problem` (like :mod:`.priors`).  Each term is a
measured motion ``T_ab`` of the camera from keyframe ``a`` to keyframe ``b``
(optical frame ``b`` in optical frame ``a``, e.g. lidar or wheel odometry of
``base_link`` carried through the static mount, see :mod:`.motion`) with a
square-root information matrix ``W`` (6 × 6: the rotation error in radians,
expressed in frame ``b``, then the translation error in metres, in frame ``a``;
a 6-vector ``σ`` means ``diag(1/σ)``; between consecutive keyframes the two
frames differ by a few degrees, so noise given in one camera frame serves both).
With the unknowns ``T_cam_map = (R, t)`` of the two cameras::

    R_ab = R_a R_bᵀ,   t_ab = t_a − R_a R_bᵀ t_b          (pose of b in a)
    r = W · [log(R_measᵀ R_ab), t_ab − s t_meas]

with ``s`` one scale common to every measured motion (an unknown with the
prior ``(s − 1) / σ_s``, ``BundleConfig.motion_scale_sigma``; held at 1 when
that is 0): odometry whose scale is a little off would otherwise stretch the
map as much as the markers' sizes let it.  ``∂r/∂s = −W [0, t_meas]``.

Analytic Jacobian (``R = exp(φ) R0``, a change ``δφ`` turns ``R`` by ``J_l(φ) δφ``)::

    ∂r_rot/∂φ_a =  J_l⁻¹(r) R_measᵀ J_l(φ_a)      ∂r_rot/∂φ_b = −J_l⁻¹(r) E J_l(φ_b),  E = R_measᵀ R_ab
    ∂t_ab/∂φ_a  =  [R_ab t_b]× J_l(φ_a)            ∂t_ab/∂φ_b  = −R_ab [t_b]× J_l(φ_b)
    ∂t_ab/∂t_a  =  I                               ∂t_ab/∂t_b  = −R_ab

so the map cannot slide where no marker links the two ends of a drive: the
motion between keyframes holds it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .lie import left_jacobian, left_jacobian_inverse
from .lie import skew as _skew


class RelativePoseTerms:
    """Rows, residuals and Jacobian values of the relative-pose prior (needs ``_Problem``'s attributes)."""

    def _rel_pattern(self, row: int, pr: list, pcol: list) -> int:
        self.rel = []  # (camera a, camera b, R_meas (3,3), t_meas (3,), W (6,6))
        for fa, fb, T_ab, sig in self.opts.relative_poses:
            ca, cb = self.cam_of[int(fa)], self.cam_of[int(fb)]
            if ca < 0 or cb < 0 or ca == cb:
                continue
            T_ab = np.asarray(T_ab, float)
            sig = np.asarray(sig, float)
            w = sig if sig.shape == (6, 6) else np.diag(1.0 / np.broadcast_to(sig, (6,)))
            self.rel.append((int(ca), int(cb), T_ab[:3, :3], T_ab[:3, 3], w))
            cols = list(6 * ca + np.arange(6)) + list(6 * cb + np.arange(6))
            cols += [self.scol] if self.scol >= 0 else []
            for _ in range(6):
                pr += [row] * len(cols)
                pcol += cols
                row += 1
        if self.rel and self.scol >= 0:  # the scale's prior
            pr.append(row)
            pcol.append(self.scol)
            row += 1
        return row

    def _scale(self, x) -> float:
        return float(x[self.scol]) if self.scol >= 0 else 1.0

    def _rel_parts(self, x):
        a = np.array([e[0] for e in self.rel], int)
        b = np.array([e[1] for e in self.rel], int)
        Rm = np.array([e[2] for e in self.rel])
        tm = np.array([e[3] for e in self.rel])
        w = np.array([e[4] for e in self.rel])
        phic, Rc, tc, _, _, _ = self.unpack(x)
        Rab = Rc[a] @ np.swapaxes(Rc[b], 1, 2)
        tab = tc[a] - np.einsum("nij,nj->ni", Rab, tc[b])
        E = np.swapaxes(Rm, 1, 2) @ Rab
        rrot = Rotation.from_matrix(E).as_rotvec()
        return a, b, Rm, tm, w, phic, Rc, tc, Rab, tab, E, rrot

    def _rel_res(self, x) -> np.ndarray:
        if not self.rel:
            return np.zeros(0)
        *_, w, _, _, _, _, tab, _, rrot = self._rel_parts(x)
        tm = np.array([e[3] for e in self.rel])
        r = np.einsum("nij,nj->ni", w, np.column_stack([rrot, tab - self._scale(x) * tm])).ravel()
        if self.scol >= 0:
            r = np.append(r, (self._scale(x) - 1.0) / self.opts.motion_scale_sigma)
        return r

    def _rel_jac(self, x) -> list[np.ndarray]:
        if not self.rel:
            return []
        a, b, Rm, tm, w, phic, _, tc, Rab, _, E, rrot = self._rel_parts(x)
        Jla, Jlb = left_jacobian(phic[a]), left_jacobian(phic[b])
        Ji = left_jacobian_inverse(rrot)
        n = len(a)
        J = np.zeros((n, 6, 13 if self.scol >= 0 else 12))
        J[:, :3, 0:3] = Ji @ np.swapaxes(Rm, 1, 2) @ Jla
        J[:, :3, 6:9] = -Ji @ E @ Jlb
        J[:, 3:, 0:3] = _skew(np.einsum("nij,nj->ni", Rab, tc[b])) @ Jla
        J[:, 3:, 3:6] = np.eye(3)
        J[:, 3:, 6:9] = -Rab @ _skew(tc[b]) @ Jlb
        J[:, 3:, 9:12] = -Rab
        if self.scol < 0:
            return [(w @ J).ravel()]
        J[:, 3:, 12] = -tm
        return [(w @ J).ravel(), np.array([1.0 / self.opts.motion_scale_sigma])]
