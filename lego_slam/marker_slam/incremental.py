"""Sequential (tracking) initialisation of a marker map: multi-marker PnP, then place and average.

Why not only the spanning tree of :mod:`.graph`?  Its edges are relative
poses of two *single-marker* poses, whose orientation is poor at 2 m (the
tilt moves the corners by hundredths of a pixel per degree): several degrees
per edge.  On a 360° turn the tree is a chain of ~50 such edges and the
error walks (≈ 2° · √50 ≈ 14° at the far end, half a metre of position),
far outside the basin of the bundle adjustment.  Tracking avoids that: each
frame's camera pose comes from *all* its known markers' corners at once
(:func:`.localize.locate_frame`), whose spread across the image pins the
orientation to a fraction of a degree; a new marker is placed through that
camera pose (its position is good, its orientation only starts the
average), and every marker keeps the weighted mean of all its placements.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..aruco import marker_object_points
from ..geometry import invert_transform, make_transform
from .graph import sighting_sigma
from .localize import locate_frame
from .observe import Observations


def tracking_map(
    obs: Observations, root: int | None = None, *, threshold: float = 10.0, refresh: int = 1
) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """Initial marker and camera poses by tracking through the frames in order.

    Parameters
    ----------
    root : int, optional — marker defining the frame (default: the first one seen)
    threshold : float, pixels — marker inlier threshold of the per-frame PnP
    refresh : int — recompute each marker's mean every ``refresh`` placements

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
    for f in order:
        if f == f0 - 1:
            prev = cams.get(f0)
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
    return markers, cams


def _mean(samples: list[tuple[np.ndarray, float]]) -> np.ndarray:
    T = np.array([s[0] for s in samples])
    w = np.array([s[1] for s in samples])
    t = (w[:, None] * T[:, :3, 3]).sum(0) / w.sum()
    R = Rotation.from_matrix(T[:, :3, :3]).mean(weights=w).as_matrix()
    return make_transform(R, t)
