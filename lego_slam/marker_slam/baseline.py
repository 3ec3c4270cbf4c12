"""The report's marker mapper, as written (Listings 2 and 3): chain each new marker through a known one.

Listing 2 turns every detected marker into a pose ``T_cam_m``; Listing 3,
``updateMap``, keeps a dictionary ``map[id] = T_map_m``:

* the first marker ever seen *is* the map frame (``map[first] = I``) — the kit
  then turns the finished map and cameras once into the z-up
  :data:`~.markermap.MARKER_MAP_FRAME` built on that marker
  (:func:`~.markermap.root_to_marker_map`, a wall marker assumed);
* in a later frame, a marker not yet in the map is placed through a marker
  already in it (the reference) seen in the same frame:
  ``map[id] = map[ref] · inv(T_cam_ref) · T_cam_m``;
* a marker already in the map is never revised.

Every placement inherits the error of its reference, so the errors of
single-marker poses add up from hand-over to hand-over: the "spiral" the
report saw.  The camera is located through the reference marker alone
(``T_map_cam = map[ref] · inv(T_cam_ref)``), which jumps when the reference
changes (the "seam" between two markers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.geometry import invert_transform
from .markermap import MARKER_MAP_FRAME, WALL_UP, MarkerMap, root_to_marker_map
from .observe import Observations


def update_map(marker_map: dict[int, np.ndarray], detected: dict[int, np.ndarray]) -> int | None:
    """Listing 3: add the markers of one frame to ``marker_map`` (modified in place).

    Parameters
    ----------
    marker_map : dict id → (4, 4) ``T_map_m``
    detected : dict id → (4, 4) ``T_cam_m`` of this frame, in detection order

    Returns
    -------
    The id of the reference marker used (the first detected one already in
    the map), or ``None`` when no detected marker is known yet.

    Examples
    --------
    >>> T = np.eye(4); T[0, 3] = 0.3
    >>> m = {}
    >>> update_map(m, {4: np.eye(4), 5: T})
    4
    >>> m[5][:3, 3].tolist()
    [0.3, 0.0, 0.0]
    """
    if not detected:
        return None
    if not marker_map:
        marker_map[next(iter(detected))] = np.eye(4)
    ref = next((i for i in detected if i in marker_map), None)
    if ref is None:
        return None
    T_map_cam = marker_map[ref] @ invert_transform(detected[ref])
    for i, T_cam_m in detected.items():
        if i not in marker_map:
            marker_map[i] = T_map_cam @ T_cam_m
    return ref


@dataclass
class BaselineResult:
    """The baseline map and the camera poses it implies.

    Attributes
    ----------
    map : MarkerMap — frame: :data:`~.markermap.MARKER_MAP_FRAME` on the first marker seen (z up)
    T_map_cam : (F, 4, 4) float — same frame; NaN for frames with no known marker
    reference : (F,) int — reference marker of each frame (-1: none)
    order : list of int — ids in the order they entered the map
    """

    map: MarkerMap
    T_map_cam: np.ndarray
    reference: np.ndarray
    order: list[int]


def baseline_map(obs: Observations) -> BaselineResult:
    """Run :func:`update_map` over every frame of ``obs`` (the report's algorithm)."""
    obs.require_markers()
    marker_map: dict[int, np.ndarray] = {}
    order: list[int] = []
    T_map_cam = np.full((obs.n_frames, 4, 4), np.nan)
    reference = np.full(obs.n_frames, -1, dtype=int)
    starts = np.searchsorted(obs.frame, np.arange(obs.n_frames + 1))
    for f in range(obs.n_frames):
        sl = slice(starts[f], starts[f + 1])
        detected = {}
        for i, T in zip(obs.ids[sl].tolist(), obs.T_cam_m[sl]):
            detected.setdefault(i, T)  # a repeated id: the report's dict keeps one
        ref = update_map(marker_map, detected)
        order += [i for i in marker_map if i not in order]
        if ref is not None:
            reference[f] = ref
            T_map_cam[f] = marker_map[ref] @ invert_transform(detected[ref])
    ids = np.array(order, dtype=int)
    T = root_to_marker_map(WALL_UP)  # Listing 3's frame (the first marker's) → z-up marker_map
    mm = MarkerMap(
        ids, T @ np.array([marker_map[i] for i in order]).reshape(-1, 4, 4), obs.size, obs.dictionary,
        root=order[0], frame_id=MARKER_MAP_FRAME, method="baseline (report Listing 3)",
    )  # fmt: skip
    return BaselineResult(mm.sorted(), T @ T_map_cam, reference, order)
