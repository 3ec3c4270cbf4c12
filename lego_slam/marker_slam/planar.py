"""Planar localisation: a robot on a flat floor has three degrees of freedom, not six.

The 6-DOF PnP of :mod:`.localize` leaves the camera's pitch and height
weakly observed when the markers hang on one horizontal line (the kit's
room: every marker 25 cm above the floor) — they are seen only through the
12 cm height of each marker.  But the robot's ``base_link`` rolls on the
floor: its height, roll and pitch in the map are constants.  So

1. the floor is estimated once from all frames located with several markers:
   the plane through the ``base_link`` origins (robust mean of their up axes
   and heights), giving a frame ``F`` with z up;
2. each frame is solved again for ``(x, y, yaw)`` in ``F`` only (Gauss–Newton
   on the corners of the frame's inlier markers), with
   ``T_map_cam = F · T(x, y, yaw) · T_base_cam``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import MarkerError
from ..core.geometry import (
    invert_transform,
    make_transform,
    se2_from_transform,
    transform_from_se2,
    wrap_angle,
)
from .localize import Localization, _project
from .markermap import MarkerMap
from .observe import Observations


@dataclass(frozen=True)
class PlanarConfig:
    """Settings of :func:`localize_planar`.

    Attributes
    ----------
    iterations : int
        Gauss–Newton iterations per frame.
    threshold : float
        Marker inlier threshold, pixels (all visible markers are re-tested).
    motion_sigma : (σx, σy, σyaw) or None
        Metres, metres, radians.  Tracking: the constant-velocity prediction from
        the previous frames enters as a prior worth one pixel per σ (it only matters
        where few markers are seen, e.g. one face-on marker, whose image hardly
        changes as the camera orbits it); None: frames are independent.
    max_gap : int
        Frames after which the prediction is dropped; σ grows with the frames elapsed.
    gate : float
        A solution more than ``gate`` σ from the prediction (the robot turned or
        braked, or the previous pose was wrong) is solved again without it.
    """

    iterations: int = 8
    threshold: float = 3.0
    motion_sigma: tuple[float, float, float] | None = (0.02, 0.02, 0.02)
    max_gap: int = 3
    gate: float = 5.0


def floor_frame(loc: Localization, *, min_markers: int = 3) -> np.ndarray:
    """(4, 4) ``T_map_floor``: z = the floor's normal, origin on the plane of the ``base_link`` origins."""
    ok = loc.located & (loc.n_markers >= min_markers)
    if ok.sum() < 3:
        ok = loc.located
    if ok.sum() < 3:
        raise MarkerError(f"planar localisation: {int(ok.sum())} located frames, at least 3 needed")
    T = loc.T_map_cam[ok] @ invert_transform(loc.T_base_cam)
    z = np.median(T[:, :3, 2], axis=0)
    z /= np.linalg.norm(z)
    h = float(np.median(T[:, :3, 3] @ z))
    x = T[0, :3, 0] - (T[0, :3, 0] @ z) * z
    x /= np.linalg.norm(x)
    return make_transform(np.column_stack([x, np.cross(z, x), z]), h * z)


def localize_planar(
    obs: Observations,
    marker_map: MarkerMap,
    loc: Localization,
    *,
    floor: np.ndarray | None = None,
    config: PlanarConfig | None = None,
) -> Localization:
    """Re-solve every located frame of ``loc`` for the robot's ``(x, y, yaw)`` on the floor.

    Parameters
    ----------
    loc : Localization from :func:`.localize.localize` (its inliers and starting poses)
    floor : (4, 4) ``T_map_floor``; default :func:`floor_frame` of ``loc``
    config : PlanarConfig — iterations, inlier threshold, motion prior (default ``PlanarConfig()``)
    """
    config = config or PlanarConfig()
    F = floor_frame(loc) if floor is None else np.asarray(floor, float)
    Finv = invert_transform(F)
    mc = marker_map.corners()
    by_id = {int(i): mc[k] for k, i in enumerate(marker_map.ids)}
    norm = obs.normalized()
    focal = 0.5 * (obs.camera.K[0, 0] + obs.camera.K[1, 1])
    Tbc = loc.T_base_cam
    T_out = np.full_like(loc.T_map_cam, np.nan)
    rms = np.full(len(loc.stamps), np.nan)
    starts = np.searchsorted(obs.frame, np.arange(obs.n_frames + 1))
    eps = 1e-6

    sig = None if config.motion_sigma is None else np.asarray(config.motion_sigma, float)
    pred = None  # constant-velocity prediction of this frame's (x, y, yaw)
    gap = 1

    def prior_chi(p):
        d = p - pred
        d[2] = wrap_angle(d[2])
        return d / (sig * gap)

    def residual(p, obj, img, with_prior=True):
        Tcm = invert_transform(F @ transform_from_se2(p) @ Tbc)
        r = focal * (_project(Tcm, obj) - img).ravel()
        if with_prior and pred is not None and sig is not None:
            r = np.concatenate([r, prior_chi(p)])  # 1 px per sigma
        return r

    def solve(p, obj, img):
        p_in = p
        p = _gauss_newton(p, obj, img, True)
        if pred is not None and sig is not None and np.abs(prior_chi(p)).max() > config.gate:
            p = _gauss_newton(p_in, obj, img, False)  # the corners contradict the prediction
        return p

    def _gauss_newton(p, obj, img, with_prior):
        for _ in range(config.iterations):
            r = residual(p, obj, img, with_prior)
            with np.errstate(invalid="ignore"):  # a corner behind the camera: inf − inf
                J = np.column_stack(
                    [(residual(p + eps * e, obj, img, with_prior) - r) / eps for e in np.eye(3)]
                )
            if not np.all(np.isfinite(J)):
                return p
            dp = np.linalg.lstsq(J, -r, rcond=None)[0]
            p = p + dp
            if np.abs(dp).max() < 1e-9:
                break
        return p

    def marker_errors(p, obj_all, img_all):
        r = residual(p, obj_all, img_all, with_prior=False).reshape(-1, 4, 2)
        return np.sqrt(np.mean(np.sum(r**2, axis=2), axis=1))

    n_mk = loc.n_markers.copy()
    outlier = loc.outlier.copy()
    prev, prev2, fprev = None, None, -10
    for f in np.flatnonzero(loc.located):
        gap = f - fprev
        if prev is not None and gap <= config.max_gap:
            step = (prev - prev2) * gap if prev2 is not None else np.zeros(3)
            pred = prev + step
        else:
            pred, prev2 = None, None
        idx = np.arange(starts[f], starts[f + 1])
        idx = idx[np.isin(obs.ids[idx], marker_map.ids)]
        if len(idx) == 0:
            continue
        obj_all = np.concatenate([by_id[int(i)] for i in obs.ids[idx]])
        img_all = norm[idx].reshape(-1, 2)
        starts_p = [se2_from_transform(Finv @ loc.T_map_cam[f] @ invert_transform(Tbc))]
        if prev is not None:
            starts_p.append(prev)
        best = None
        for p0 in starts_p:
            inl = ~loc.outlier[idx]
            if not inl.any():
                inl = np.ones(len(idx), bool)
            for _ in range(3):  # solve on the inliers, re-select among all visible markers
                sel = np.repeat(inl, 4)
                p0 = solve(p0, obj_all[sel], img_all[sel])
                e = marker_errors(p0, obj_all, img_all)
                new = e < config.threshold
                if not new.any() or np.array_equal(new, inl):
                    break
                inl = new
            key = (int((e < config.threshold).sum()), -float(np.sum(np.minimum(e, config.threshold))))
            if best is None or key > best[0]:
                best = (key, p0, e < config.threshold, e)
        _, p, inl, e = best
        T_out[f] = F @ transform_from_se2(p) @ Tbc
        rms[f] = float(np.sqrt(np.mean(e[inl] ** 2))) if inl.any() else np.nan
        n_mk[f] = int(inl.sum())
        outlier[idx] = ~inl
        prev2 = prev if (prev is not None and f - fprev == 1) else None
        prev, fprev = p, f
    return Localization(loc.stamps, T_out, n_mk, rms, outlier, Tbc)
