"""Sequential (tracking) initialisation of a marker map: multi-marker PnP, then place and average.

Why not only the spanning tree of :mod:`.graph`?  Its edges are relative
poses of two *single-marker* poses, whose orientation is poor at a few
metres (the tilt moves the corners by a small fraction of a pixel per
degree): several degrees per edge.  On a 360° turn the tree is a long
chain of such edges, and the error walks (it grows with the square root of
the number of edges) far outside the basin of the bundle adjustment.
Tracking avoids that: each frame's camera pose comes from *all* its known
markers' corners at once (:func:`.localize.locate_frame`), whose spread
across the image pins the orientation to a fraction of a degree; a new
marker is placed through that camera pose (its position is good, its
orientation only starts the average), and every marker keeps the weighted
mean of all its placements.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..aruco import marker_object_points
from ..core.geometry import invert_transform, make_transform
from .bundle import BundleConfig, bundle_adjust
from .graph import sighting_sigma
from .localize import locate_frame
from .observe import Observations


def tracking_map(
    obs: Observations,
    root: int | None = None,
    *,
    threshold: float = 10.0,
    refresh: int = 1,
    adjust_every: float = 0.0,
    passes: int = 2,
) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """Initial marker and camera poses by tracking through the frames in order.

    Parameters
    ----------
    root : int, optional — marker defining the frame (default: the first one seen)
    threshold : float, pixels — marker inlier threshold of the per-frame PnP
    refresh : int — recompute each marker's mean every ``refresh`` placements
    adjust_every : float — if > 0, bundle-adjust everything so far (wide loss, few
        iterations) whenever the map has grown by this fraction: drift is removed
        before it is built upon (needed when the camera travels, e.g. ``room_loop``)
    passes : int — go through the frames again for those not located before

    Returns
    -------
    T_map_m : dict id → (4, 4), T_map_cam : dict frame → (4, 4) (located frames only)
    """
    root = int(obs.ids[0]) if root is None else int(root)
    norm = obs.normalized()
    sigma = sighting_sigma(obs)
    focal = 0.5 * (obs.camera.K[0, 0] + obs.camera.K[1, 1])
    obj = marker_object_points(obs.size)
    markers: dict[int, np.ndarray] = {}
    samples: dict[int, list[tuple[np.ndarray, float]]] = {}
    cams: dict[int, np.ndarray] = {}
    starts = np.searchsorted(obs.frame, np.arange(obs.n_frames + 1))
    # start in the first frame that sees the root
    f0 = int(obs.frame[np.flatnonzero(obs.ids == root)[0]])
    s0 = starts[f0] + int(np.flatnonzero(obs.ids[starts[f0] : starts[f0 + 1]] == root)[0])
    markers[root] = np.eye(4)
    prev = invert_transform(obs.T_cam_m[s0])
    order = list(range(f0, obs.n_frames)) + list(range(f0 - 1, -1, -1))
    for _ in range(max(0, passes - 1)):
        order += [-1] + list(range(obs.n_frames))  # -1: a new pass starts
    last_size = 1
    for f in order:
        if f == -1 or f == f0 - 1:
            prev = None if f == -1 else cams.get(f0)
            continue
        if f in cams and f != f0:
            prev = cams[f]
            continue
        idx = np.arange(starts[f], starts[f + 1])
        known = [s for s in idx if int(obs.ids[s]) in markers]
        if not known:
            continue
        kid = [int(obs.ids[s]) for s in known]
        corners = np.array([np.einsum("ij,nj->ni", markers[i][:3, :3], obj) + markers[i][:3, 3] for i in kid])
        hyps = [markers[i] @ invert_transform(obs.T_cam_m[s]) for i, s in zip(kid, known)]
        if prev is not None:
            hyps.insert(0, prev)
        T, inl, _ = locate_frame(corners, norm[known], hyps, focal=focal, threshold=threshold)
        if T is None:
            continue
        cams[f] = T
        prev = T
        for s in idx:
            i = int(obs.ids[s])
            if i == root:
                continue
            if i in markers and i in kid and not inl[kid.index(i)]:
                continue
            samples.setdefault(i, []).append((T @ obs.T_cam_m[s], 1.0 / sigma[s] ** 2))
            if i not in markers or len(samples[i]) % max(1, refresh) == 0:
                markers[i] = _mean(samples[i])
        if adjust_every > 0 and len(markers) >= 3 and len(markers) >= (1 + adjust_every) * last_size:
            markers, cams = _adjust(obs, markers, cams, root)
            prev = cams.get(f, prev)
            last_size = len(markers)
            for i in markers:  # restart the averages from the adjusted poses
                samples[i] = [(markers[i], 1e6)]
    return markers, cams


def _mean(samples: list[tuple[np.ndarray, float]]) -> np.ndarray:
    T = np.array([s[0] for s in samples])
    w = np.array([s[1] for s in samples])
    t = (w[:, None] * T[:, :3, 3]).sum(0) / w.sum()
    R = Rotation.from_matrix(T[:, :3, :3]).mean(weights=w).as_matrix()
    return make_transform(R, t)


def _adjust(obs, markers, cams, root):
    frames = sorted(cams)
    step = max(1, len(frames) // 60)
    keep = set(frames[::step]) | set(frames[-3:])
    sub = {f: cams[f] for f in keep}
    ba = bundle_adjust(obs, markers, sub, root, BundleConfig(f_scale=30.0, max_nfev=15))
    new_m = dict(zip(ba.marker_ids.tolist(), ba.T_map_m))
    adj = dict(zip(ba.frames.tolist(), ba.T_map_cam))
    # frames not in the adjustment follow their nearest adjusted neighbour's correction
    keys = np.array(sorted(adj))
    out = {}
    for f, T in cams.items():
        k = int(keys[np.argmin(np.abs(keys - f))])
        out[f] = adj[k] @ invert_transform(cams[k]) @ T
    return new_m, out


def map_from_cameras(obs: Observations, T_map_cam: np.ndarray) -> dict[int, np.ndarray]:
    """Initial marker poses from known (approximate) camera poses (F, 4, 4), e.g. wheel odometry.

    Each marker takes the weighted mean of ``T_map_cam[f] · T_cam_m`` over its
    sightings (frames whose pose is NaN are skipped).
    """
    sigma = sighting_sigma(obs)
    out = {}
    for i in obs.marker_ids:
        s = np.flatnonzero(obs.ids == i)
        s = s[np.isfinite(T_map_cam[obs.frame[s], 0, 0])]
        if len(s):
            out[int(i)] = _mean([(T_map_cam[obs.frame[k]] @ obs.T_cam_m[k], 1.0 / sigma[k] ** 2) for k in s])
    return out
