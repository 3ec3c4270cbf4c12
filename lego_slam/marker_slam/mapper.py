"""The improved marker mapper: keep every sighting, spanning-tree start, bundle adjustment.

Steps of :func:`build_marker_map`:

1. refuse hopeless input (no marker, a single marker) with a clear
   :class:`MarkerError`; report an id detected twice in one frame;
2. an initial map rooted at the first marker seen (the map frame): by
   tracking (:mod:`.incremental`, default) or from the minimum spanning tree
   of the co-visibility graph (:mod:`.graph`, ``init="tree"``: fine for a
   few markers seen from many places, hopeless for a long chain like a
   360° turn — see :mod:`.incremental`);
3. initial camera poses by robust PnP against that map (:mod:`.localize`);
4. consistency: a marker whose corners no camera pose fitted by the *other*
   markers of the frame can explain, in many frames, is two physical markers
   sharing an id (or a marker that moved) — reported, or dropped on request;
5. bundle adjustment of all markers and cameras (:mod:`.bundle`), which
   also closes the loop when the camera comes back to the first markers —
   and, given the robot's odometry (``motion=``, :mod:`.motion`), keeps its
   relative motion between keyframes as a prior where the co-visible
   markers never close the loop;
6. one fixed rotation into the z-up :data:`~.markermap.MARKER_MAP_FRAME`
   (:func:`~.markermap.root_to_marker_map` of ``config.bundle.up``): steps 2–5 work
   in the root marker's own frame (x along it, y up its face, z out of the
   wall); the map, the initial map and the bundle adjustment's marker and camera
   poses are all turned by the same ``T_mm_root`` before they are returned, so
   the origin is the root marker's centre, z the vertical, x the root marker's
   x made horizontal.  Localising against the returned map gives poses in that
   frame too.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..aruco.dictionary import get_dictionary
from ..core.errors import MarkerError
from ..core.geometry import invert_transform
from .bundle import BundleConfig, BundleResult, bundle_adjust
from .graph import covisibility_graph, spanning_tree_map
from .incremental import map_from_cameras, tracking_map
from .localize import Localization, localize
from .markermap import MARKER_MAP_FRAME, MarkerMap, root_to_marker_map
from .motion import WHEELS, MotionNoise, motion_priors
from .observe import Observations
from .walls import fit_walls


@dataclass(frozen=True)
class MapperConfig:
    """Settings of :func:`build_marker_map`.

    Attributes
    ----------
    bundle : BundleConfig
        Robust loss and priors of the bundle adjustment (common height, vertical walls).
    keyframe_step : int or None
        Bundle-adjust every n-th located frame only (the others are localised
        afterwards with :func:`localize`); None: a step giving about
        ``max_keyframes`` keyframes (plus the frames that rarely seen markers
        need, see :func:`select_camera_keyframes`).
    max_keyframes : int
        Keyframes aimed at when ``keyframe_step`` is None.
    on_inconsistent : {"raise", "drop"}
        What to do with an id seen at two places.
    threshold : float
        Marker inlier threshold of the PnP steps, pixels.
    inconsistent_px : float
        A sighting the optimised map misses by more than this (corner RMS, pixels)
        contradicts its frame; many such: an id at two places.
    walls : bool
        Fit vertical wall planes to the first optimised map (:func:`.walls.fit_walls`)
        and make the final pass keep each marker on its wall.
    odometry_sigma : (float, float)
        Standard deviation of the ``odometry`` distance prior: relative (per metre
        moved) and absolute (metres).
    motion_noise : MotionNoise
        Standard deviations of the ``motion`` relative-pose prior (:mod:`.motion`).
    min_cell_px : float
        A marker whose image is never larger than this many pixels per cell of its grid
        (the bits and the black border: 6 cells a side for a 4×4 dictionary, so 24 px a
        side at 4 px a cell) is left out (:attr:`MapperResult.dropped`).  Decoded, its
        position is still poor: the distance comes from the apparent size, so a tenth of
        a pixel of corner bias on a side of a few cells of a few pixels is centimetres at a
        few metres, and it is the same in every sighting (a neighbour's edge grazing its
        border, the corner refinement on a border of a pixel or two): many sightings do not
        average it away, and views from one direction do not triangulate it.  A marker seen
        once larger, from nearer, is kept with all its sightings.  0 keeps every marker.
    """

    bundle: BundleConfig = field(default_factory=BundleConfig)
    keyframe_step: int | None = None
    max_keyframes: int = 150
    on_inconsistent: str = "raise"
    threshold: float = 3.0
    inconsistent_px: float = 20.0
    walls: bool = False
    odometry_sigma: tuple[float, float] = (0.02, 0.005)
    motion_noise: MotionNoise = WHEELS
    min_cell_px: float = 4.0


def too_small(obs: Observations, min_cell_px: float) -> list[int]:
    """Ids whose largest image, over all their sightings, has fewer than ``min_cell_px`` pixels per grid cell.

    The side is the mean of the four corner-to-corner distances (pixels); a marker of
    an ``N×N`` dictionary has ``N + 2`` cells a side (the black border included).
    """
    if min_cell_px <= 0 or len(obs) == 0:
        return []
    c = np.asarray(obs.corners, dtype=float)
    side = np.linalg.norm(c - np.roll(c, -1, axis=1), axis=2).mean(axis=1)
    cells = _grid_cells(obs.dictionary)
    return [int(i) for i in np.unique(obs.ids) if side[obs.ids == i].max() < min_cell_px * cells]


def _grid_cells(dictionary: str) -> int:
    """Cells a side of a marker of ``dictionary``, its black border included: ``DICT_4X4_100`` → 6."""
    return int(get_dictionary(dictionary).markerSize) + 2


@dataclass
class MapperResult:
    """What :func:`build_marker_map` produced.

    Attributes
    ----------
    map : MarkerMap — optimised, in :data:`~.markermap.MARKER_MAP_FRAME` (z up, origin the root
        marker's centre; see the module docstring)
    initial : MarkerMap — the initial map (tracking, spanning tree or from camera poses)
        before optimisation, same frame
    bundle : BundleResult — its ``T_map_m`` and ``T_map_cam`` in the same frame
    keyframes : (C,) int — frames given to the bundle adjustment
    dropped : list of int — ids left out (unconnected, or inconsistent with ``on_inconsistent="drop"``)
    inconsistent : dict id → description
    """

    map: MarkerMap
    initial: MarkerMap
    bundle: BundleResult
    keyframes: np.ndarray
    dropped: list[int]
    inconsistent: dict[int, str]


def duplicate_in_frame(obs: Observations) -> dict[int, list[int]]:
    """Ids detected more than once in the same frame → the frames where it happened."""
    out: dict[int, list[int]] = {}
    key = obs.frame.astype(np.int64) * 1_000_000 + obs.ids
    u, c = np.unique(key, return_counts=True)
    for k in u[c > 1]:
        out.setdefault(int(k % 1_000_000), []).append(int(k // 1_000_000))
    return out


def inconsistent_markers(
    obs: Observations, loc: Localization, *, min_frames: int = 3, min_fraction: float = 0.2
) -> dict[int, str]:
    """Ids whose sightings the frame's other markers contradict in many frames.

    ``loc`` must come from :func:`localize` (its ``outlier`` flags: sightings
    the frame's best pose reprojects more than the threshold away).  An id is
    inconsistent when at least ``min_frames`` of its sightings, and at least
    ``min_fraction`` of them, are outliers in frames located with another marker.
    """
    out = {}
    ok = loc.located[obs.frame] & (loc.n_markers[obs.frame] >= 1)
    for i in obs.marker_ids:
        s = (obs.ids == i) & ok
        bad = s & loc.outlier
        nb, ns = int(bad.sum()), int(s.sum())
        if nb >= min_frames and nb >= min_fraction * ns:
            frames = obs.frame[bad]
            out[int(i)] = (
                f"marker {int(i)}: {nb} of {ns} sightings contradict the other markers of their frame "
                f"(frames {int(frames.min())}–{int(frames.max())}): two markers with id {int(i)}, or one that moved"
            )
    return out


def select_camera_keyframes(
    obs: Observations, frames: np.ndarray, step: int, min_sightings: int = 3
) -> np.ndarray:
    """Every ``step``-th of ``frames``, plus frames until each marker has ``min_sightings`` in them.

    A marker seen in few frames would otherwise be optimised from one or no
    keyframe (or not at all).
    """
    frames = np.asarray(frames, dtype=int)
    keys = set(frames[:: max(1, int(step))].tolist())
    ok = np.isin(obs.frame, frames)
    for i in np.unique(obs.ids[ok]):
        fi = np.unique(obs.frame[ok & (obs.ids == i)])
        have = np.isin(fi, list(keys)).sum()
        if have < min_sightings:
            extra = [f for f in fi if f not in keys][: min_sightings - have]
            keys.update(int(f) for f in extra)
    return np.array(sorted(keys), dtype=int)


def build_marker_map(
    obs: Observations,
    config: MapperConfig | None = None,
    *,
    init: str | np.ndarray = "tracking",
    odometry: np.ndarray | None = None,
    motion: np.ndarray | None = None,
) -> MapperResult:
    """Map the markers of ``obs`` (see the module docstring).

    Parameters
    ----------
    obs : Observations — every marker sighting
    config : MapperConfig — keyframes, thresholds, bundle adjustment and its priors
        (default ``MapperConfig()``)
    init : {"tracking", "tree"} or (F, 4, 4) array — initial map; an array gives
        approximate camera poses ``T_X_cam`` of every frame (NaN: unknown), e.g.
        wheel odometry composed with the camera mount, from which the markers start
    odometry : (F, 4, 4) array, optional — camera poses from another sensor (e.g. wheel
        odometry · mount, NaN where unknown): the distance the camera moved between
        consecutive keyframes becomes a prior (``config.odometry_sigma``); it fixes the
        scale along drives whose co-visible markers never close a loop
    motion : (F, 4, 4) array, optional — camera poses ``T_odom_cam`` from the robot's own
        motion (:func:`.motion.camera_motion` of lidar or wheel odometry, NaN where unknown):
        the whole relative pose between consecutive keyframes becomes a prior
        (:mod:`.relpose`) with ``config.motion_noise`` standard deviations; it holds the map
        together where the co-visible markers never close the loop (``room_loop``)

    Raises
    ------
    MarkerError
        No marker, a single marker, an id seen twice in one frame or at two
        places (``on_inconsistent="raise"``), markers never seen together.
    """
    config = config or MapperConfig()
    obs.require_markers()
    inconsistent: dict[int, str] = {}
    dup = duplicate_in_frame(obs)
    for i, frames in dup.items():
        shown = ", ".join(str(f) for f in frames[:5]) + (", …" if len(frames) > 5 else "")
        inconsistent[i] = (
            f"marker {i}: detected twice in the same frame, in {len(frames)} frame(s) ({shown}): "
            f"two markers share id {i}"
        )
    if inconsistent and config.on_inconsistent == "raise":
        raise MarkerError(f"{obs.source}: " + "; ".join(inconsistent.values()))
    tiny = too_small(obs, config.min_cell_px)
    work = obs.without(set(dup) | set(tiny)) if dup or tiny else obs
    if len(work.marker_ids) < 2:
        work.require_markers()
    graph = covisibility_graph(work)
    if len(graph.edges) == 0:
        raise MarkerError(
            f"{obs.source}: {len(work.marker_ids)} markers seen, but never two in the same frame; "
            "their relative poses are unknown"
        )
    root = int(work.ids[0])
    comps = graph.components()
    main = next(c for c in comps if root in c)
    if len(main) < 2:
        root = int(comps[0][0])
        main = comps[0]
    if not isinstance(init, str):
        Tc0 = np.asarray(init, dtype=float).reshape(obs.n_frames, 4, 4)
        start = map_from_cameras(work, Tc0)
        if root not in start:  # the first marker is seen only where the camera poses are unknown
            known = [int(i) for i in work.ids if int(i) in start and int(i) in main]
            if not known:
                raise MarkerError(
                    f"{obs.source}: no marker of the map is seen in a frame with a known initial camera "
                    "pose (the odometry/init does not cover the frames with markers)"
                )
            root = known[0]
        T0 = invert_transform(start[root])  # express everything in the root marker's frame
        start = {i: T0 @ T for i, T in start.items()}
        cam0 = {int(f): T0 @ Tc0[f] for f in np.unique(work.frame) if np.isfinite(Tc0[f, 0, 0])}
        init_map = MarkerMap(list(start), np.array(list(start.values())), obs.size, obs.dictionary, root,
                             MARKER_MAP_FRAME, "from camera poses")  # fmt: skip
    elif init == "tree":
        start = spanning_tree_map(graph, root)
        init_map = MarkerMap(list(start), np.array(list(start.values())), obs.size, obs.dictionary, root,
                             MARKER_MAP_FRAME, "spanning tree")  # fmt: skip
        loc = localize(work, init_map, threshold=max(config.threshold, 10.0))
        cam0 = {int(f): loc.T_map_cam[f] for f in np.flatnonzero(loc.located)}
    elif init == "tracking":
        start, cam0 = tracking_map(
            work.without([int(i) for i in graph.ids if int(i) not in main]), root, refresh=5
        )
        init_map = MarkerMap(list(start), np.array(list(start.values())), obs.size, obs.dictionary, root,
                             MARKER_MAP_FRAME, "tracking")  # fmt: skip
    else:
        raise MarkerError(f"unknown initialisation {init!r}; use 'tracking' or 'tree'")
    dropped = sorted({int(i) for i in graph.ids if int(i) not in start} | set(tiny))
    frames = np.array(sorted(cam0), dtype=int)
    step = config.keyframe_step or max(1, int(np.ceil(len(frames) / config.max_keyframes)))
    keys = select_camera_keyframes(work, frames, step)
    cams = {int(f): cam0[int(f)] for f in keys}
    # graduated robustness: a wide loss first (a drifted loop is tens of pixels off
    # and must pull), then the narrow one
    opts = config.bundle
    if odometry is not None:
        Cod = np.asarray(odometry, dtype=float).reshape(obs.n_frames, 4, 4)[:, :3, 3]
        dist = []
        for fa, fb in zip(keys[:-1], keys[1:]):
            d = float(np.linalg.norm(Cod[fb] - Cod[fa]))
            if np.isfinite(d):
                dist.append((int(fa), int(fb), d, config.odometry_sigma[0] * d + config.odometry_sigma[1]))
        opts = replace(opts, distances=tuple(dist))
    if motion is not None:
        M = np.asarray(motion, dtype=float).reshape(obs.n_frames, 4, 4)
        opts = replace(opts, relative_poses=motion_priors(M, keys, config.motion_noise, obs.T_base_cam))
    wide = replace(opts, f_scale=max(opts.f_scale, 30.0))
    ba = bundle_adjust(work, start, cams, root, wide)
    if config.walls:
        first = MarkerMap(ba.marker_ids, ba.T_map_m, obs.size)
        opts = replace(opts, planes=fit_walls(first, np.asarray(opts.up)))
    ba = bundle_adjust(work, dict(zip(ba.marker_ids.tolist(), ba.T_map_m)),
                       dict(zip(ba.frames.tolist(), ba.T_map_cam)), root, opts)  # fmt: skip
    # check: markers the optimised map cannot explain in many frames; a second pass without them
    mm = MarkerMap(ba.marker_ids, ba.T_map_m, obs.size, obs.dictionary, root)  # root marker's frame
    loc = localize(work, mm, threshold=config.inconsistent_px)
    bad = inconsistent_markers(work, loc)
    if bad:
        inconsistent.update(bad)
        if config.on_inconsistent == "raise":
            raise MarkerError(f"{obs.source}: " + "; ".join(bad.values()))
        # start again without them: the first solution was pulled by their wrong sightings
        again = replace(config, on_inconsistent="drop")
        sub = build_marker_map(work.without(bad), again, init=init, odometry=odometry, motion=motion)
        sub.dropped[:0] = sorted(set(dropped) | set(bad))
        sub.inconsistent.update(inconsistent)
        return sub
    mm = MarkerMap(ba.marker_ids, ba.T_map_m, obs.size, obs.dictionary, root, MARKER_MAP_FRAME,
                   "bundle adjustment", {"rms_px": ba.rms_final, "keyframes": len(keys),
                                         "walls": len(opts.planes)})  # fmt: skip
    # the one conversion: root marker's frame → z-up marker_map (module docstring, step 6)
    T = root_to_marker_map(opts.up)
    ba = replace(ba, T_map_m=T @ ba.T_map_m, T_map_cam=T @ ba.T_map_cam)
    return MapperResult(mm.transformed(T), init_map.transformed(T).sorted(), ba, keys, dropped, inconsistent)


def _drop_sightings(obs: Observations, mask: np.ndarray) -> Observations:
    keep = ~mask
    return Observations(
        obs.stamps, obs.frame[keep], obs.ids[keep], obs.corners[keep], obs.T_cam_m[keep],
        obs.error[keep], obs.ambiguous[keep], obs.camera, obs.size, obs.dictionary, obs.source,
        obs.T_base_cam,
    )  # fmt: skip
