"""Loop-closure candidates by proximity, and their verification by a scan matcher.

Finding a loop closure takes two steps:

1. :func:`proximity_candidates` — keyframes whose current pose estimates lie
   within ``max_distance`` of each other but at least ``min_index_gap``
   keyframes apart in time (a KD-tree over the positions, never all pairs);
2. :func:`verify_candidates` — a matcher ``match(i, j, initial_guess) ->
   (relative_pose, information, fitness_ok)`` registers the two keyframes'
   scans from the pose-graph guess; only matches that pass its fitness test
   (and an optional gate on how far they moved from the guess) are kept.
   :func:`icp_matcher` builds such a matcher from :func:`lego_slam.icp.icp`.

:func:`add_loop_closures` does both and puts the accepted edges into a graph
as robust loop edges, so a false match that slips through is still caught by
the optimiser's kernel.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lego_slam.core.errors import LegoSlamError
from lego_slam.core.geometry import matrix_to_se2, relative, wrap_angle

from .graph import PoseGraph, PoseGraphError, information_from_covariance

if TYPE_CHECKING:
    from lego_slam.icp import ICPConfig

__all__ = [
    "LoopClosure",
    "LoopMatchConfig",
    "LoopSearchConfig",
    "Matcher",
    "add_loop_closures",
    "icp_matcher",
    "proximity_candidates",
    "submap_points",
    "verify_candidates",
]

FloatArray = NDArray[np.float64]
#: ``match(i, j, initial_guess) -> (relative_pose (3,), information (3, 3), fitness_ok)``:
#: the pose of keyframe ``j`` in the frame of keyframe ``i``.
Matcher = Callable[[int, int, FloatArray], tuple[ArrayLike, ArrayLike, bool]]


@dataclass(frozen=True)
class LoopSearchConfig:
    """Which keyframe pairs :func:`proximity_candidates` proposes (metres, radians).

    Attributes
    ----------
    max_distance : float
        Largest distance between the two positions, metres.
    min_index_gap : int
        Smallest ``j - i``: neighbours in time are already linked by odometry.
    max_yaw_difference : float, optional
        Largest heading difference, radians (e.g. for a forward-looking lidar
        with a narrow field of view).
    max_per_node : int, optional
        Keep only the nearest ``max_per_node`` candidates of each later keyframe ``j``.
    path_growth : float
        Widen the radius for pairs far apart along the trajectory, as odometry
        drift grows with distance travelled: the radius of pair ``(i, j)`` is
        ``max_distance + path_growth × (path length from i to j)``...
    max_radius : float, optional
        ...but at most this, metres (default ``max_distance`` when ``path_growth``
        is 0, else ``max_distance + path_growth × total path length``).
    """

    max_distance: float = 2.0
    min_index_gap: int = 20
    max_yaw_difference: float | None = None
    max_per_node: int | None = None
    path_growth: float = 0.0
    max_radius: float | None = None


def proximity_candidates(
    poses: ArrayLike,
    config: LoopSearchConfig | None = None,
    *,
    nodes: ArrayLike | None = None,
    exclude: set[tuple[int, int]] | None = None,
) -> NDArray[np.int64]:
    """Pairs of keyframes close in space but distant in time.

    Parameters
    ----------
    poses : (N, 3) float
        Current keyframe pose estimates ``[x, y, yaw]`` (metres, radians, map frame).
    config : LoopSearchConfig, optional
        Search radius, index gap and limits (default :class:`LoopSearchConfig`).
    nodes : (K,) int, optional
        Only pairs whose later keyframe ``j`` is one of these (e.g. the newest keyframe).
    exclude : set of (i, j), optional
        Pairs to leave out (already linked).

    Returns
    -------
    (M, 2) int
        Rows ``(i, j)`` with ``i < j``, sorted by ``j`` then by distance.

    Examples
    --------
    >>> p = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0.2, 0.1, 0]])
    >>> proximity_candidates(p, LoopSearchConfig(max_distance=0.5, min_index_gap=2)).tolist()
    [[0, 3]]
    """
    cfg = config or LoopSearchConfig()
    max_distance, path_growth = cfg.max_distance, cfg.path_growth
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise PoseGraphError(f"poses must have shape (N, 3), got {p.shape}")
    if max_distance <= 0 or cfg.min_index_gap < 1:
        raise PoseGraphError("max_distance must be positive and min_index_gap at least 1")
    if len(p) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    path = np.r_[0.0, np.cumsum(np.hypot(*np.diff(p[:, :2], axis=0).T))]
    if cfg.max_radius is None:
        cap = max_distance + path_growth * path[-1]
    else:
        cap = max(cfg.max_radius, max_distance)
    tree = cKDTree(p[:, :2])
    if nodes is None:
        pairs = tree.query_pairs(cap, output_type="ndarray").astype(np.int64)
    else:
        js = np.unique(np.asarray(nodes, dtype=np.int64))
        hits = tree.query_ball_point(p[js, :2], cap)
        pairs = np.array([(i, j) for j, h in zip(js, hits) for i in h], dtype=np.int64).reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    keep = pairs[:, 1] - pairs[:, 0] >= cfg.min_index_gap
    dist = np.hypot(*(p[pairs[:, 1], :2] - p[pairs[:, 0], :2]).T)
    radius = np.minimum(max_distance + path_growth * (path[pairs[:, 1]] - path[pairs[:, 0]]), cap)
    keep &= dist <= radius
    if cfg.max_yaw_difference is not None:
        dyaw = np.abs(wrap_angle(p[pairs[:, 1], 2] - p[pairs[:, 0], 2]))
        keep &= dyaw <= cfg.max_yaw_difference
    if exclude:
        keep &= np.array([(int(a), int(b)) not in exclude for a, b in pairs], dtype=bool)
    pairs, dist = pairs[keep], dist[keep]
    order = np.lexsort((dist, pairs[:, 1]))
    pairs, dist = pairs[order], dist[order]
    if cfg.max_per_node is not None and len(pairs):
        first = np.r_[0, np.flatnonzero(np.diff(pairs[:, 1])) + 1]
        rank = np.arange(len(pairs)) - np.repeat(first, np.diff(np.r_[first, len(pairs)]))
        pairs = pairs[rank < cfg.max_per_node]
    return pairs


@dataclass
class LoopClosure:
    """The outcome of verifying one candidate pair.

    Attributes
    ----------
    i, j : int
        Keyframes (``j`` later).
    initial_guess : (3,) float
        Pose of ``j`` in the frame of ``i`` from the pose estimates.
    z : (3,) float or None
        Matched relative pose (None when the matcher raised).
    information : (3, 3) float or None
    accepted : bool
    reason : str
        Why a candidate was rejected (empty when accepted).
    edge : int or None
        Index of the edge added by :func:`add_loop_closures`.
    """

    i: int
    j: int
    initial_guess: FloatArray
    z: FloatArray | None
    information: FloatArray | None
    accepted: bool
    reason: str = ""
    edge: int | None = None


def verify_candidates(
    poses: ArrayLike,
    candidates: ArrayLike,
    match: Matcher,
    *,
    max_correction: tuple[float, float] | None = None,
) -> list[LoopClosure]:
    """Run ``match`` on every candidate and keep those that pass.

    Parameters
    ----------
    poses : (N, 3) float
        Keyframe pose estimates (the initial guesses come from them).
    candidates : (M, 2) int
        Pairs ``(i, j)``, e.g. from :func:`proximity_candidates`.
    match : Matcher
        ``match(i, j, initial_guess) -> (relative_pose, information, fitness_ok)``.
        A :class:`lego_slam.core.errors.LegoSlamError` it raises (e.g. too few
        points) rejects the candidate; any other exception propagates.
    max_correction : (metres, radians), optional
        Reject matches that moved farther than this from the initial guess.

    Returns
    -------
    list of LoopClosure
        One per candidate, in order.
    """
    p = np.asarray(poses, dtype=float)
    out: list[LoopClosure] = []
    for i, j in np.asarray(candidates, dtype=np.int64).reshape(-1, 2).tolist():
        guess = relative(p[i], p[j])
        try:
            z, info, ok = match(i, j, guess.copy())
        except LegoSlamError as exc:
            out.append(LoopClosure(i, j, guess, None, None, False, f"matcher failed: {exc}"))
            continue
        z = np.asarray(z, dtype=float).reshape(3)
        info = np.asarray(info, dtype=float).reshape(3, 3)
        reason = "" if ok else "fitness test failed"
        if ok and not (np.all(np.isfinite(z)) and np.all(np.isfinite(info))):
            reason = "matcher returned NaN or inf"
        if not reason and max_correction is not None:
            d = relative(guess, z)
            if np.hypot(d[0], d[1]) > max_correction[0] or abs(d[2]) > max_correction[1]:
                reason = f"moved {np.hypot(d[0], d[1]):.3f} m / {abs(d[2]):.3f} rad from the guess"
        out.append(LoopClosure(i, j, guess, z, info, not reason, reason))
    return out


def add_loop_closures(
    graph: PoseGraph,
    candidates: ArrayLike,
    match: Matcher,
    *,
    max_correction: tuple[float, float] | None = None,
    robust: bool = True,
) -> list[LoopClosure]:
    """Verify ``candidates`` against the graph's current poses and add the accepted ones as loop edges."""
    closures = verify_candidates(graph.poses, candidates, match, max_correction=max_correction)
    for c in closures:
        if c.accepted:
            c.edge = graph.add_loop_edge(c.i, c.j, c.z, c.information, robust=robust)
    return closures


@dataclass(frozen=True)
class LoopMatchConfig:
    """How :func:`icp_matcher` registers two keyframes and tests and weighs the match.

    Attributes
    ----------
    icp : ICPConfig, optional
        Passed to the ICP.
    max_rmse : float, optional
        Fitness test: largest accepted inlier RMSE, metres.
    min_inlier_fraction : float
        Fitness test: smallest share of source points with a correspondence.
    min_variance : float
        Floor on the ICP covariance eigenvalues before inversion (see
        :func:`lego_slam.posegraph.information_from_covariance`).
    covariance_floor : (3, 3) float, optional
        Added to every ICP covariance before inversion (m², m·rad, rad²):
        residual-based ICP covariances are optimistic (sub-millimetre on a good
        match), and a floor keeps loop edges from overruling the odometry.
    wide_icp : ICPConfig, optional
        When the registration fails the fitness test, register again with these
        settings (a wider correspondence distance: a larger basin for a guess that
        drifted metres) and refine the result with ``icp``; the refined match
        takes the same fitness test.
    """

    icp: ICPConfig | None = None
    max_rmse: float | None = None
    min_inlier_fraction: float = 0.5
    min_variance: float = 1e-8
    covariance_floor: ArrayLike | None = None
    wide_icp: ICPConfig | None = None


def submap_points(points: Sequence[ArrayLike], poses: ArrayLike, i: int, half: int) -> FloatArray:
    """The scans of keyframes ``i - half .. i + half`` in the frame of keyframe ``i``, ``(M, 2)``.

    A loop closure registered against one keyframe scan needs the two views to
    overlap; a 180° laser passing a place at a right angle to its first visit
    shares few points with any single earlier scan.  The neighbours of ``i`` in
    time (placed by the current pose estimates, which are locally accurate) show
    the place from the directions the robot turned through, as a Cartographer
    submap does.

    Parameters
    ----------
    points : sequence of (M_k, 2) float — each keyframe's points in its own frame, metres
    poses : (K, 3) float — keyframe pose estimates ``[x, y, yaw]``
    i : int — the centre keyframe
    half : int — neighbours on each side (0: keyframe ``i`` alone)

    Examples
    --------
    >>> pts = [np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]])]
    >>> submap_points(pts, np.array([[0, 0, 0], [1.0, 0, np.pi / 2]]), 0, 1).round(6).tolist()
    [[1.0, 0.0], [1.0, 1.0]]
    """
    p = np.asarray(poses, dtype=float)
    lo, hi = max(0, i - half), min(len(points), i + half + 1)
    rel = relative(p[i], p[lo:hi])
    out = []
    for k, (dx, dy, th) in zip(range(lo, hi), rel):
        q = np.asarray(points[k], dtype=float).reshape(-1, 2)
        c, s = np.cos(th), np.sin(th)
        out.append(q @ np.array([[c, s], [-s, c]]) + [dx, dy])
    return np.concatenate(out) if out else np.zeros((0, 2))


def icp_matcher(
    points: Sequence[ArrayLike],
    config: LoopMatchConfig | None = None,
    *,
    icp: Callable | None = None,
    target: Callable[[int], ArrayLike] | None = None,
) -> Matcher:
    """A :data:`Matcher` that registers keyframe scans with ICP.

    Parameters
    ----------
    points : sequence of (M_k, 2) float
        Each keyframe's scan points in its own (robot or laser) frame, metres.
    config : LoopMatchConfig, optional
        ICP settings, fitness test and covariance floor (default :class:`LoopMatchConfig`).
    icp : callable, optional
        ``icp(source, target, init=..., config=...)`` returning a result with the
        transform ``.T`` ((3, 3), mapping source into target), ``.covariance``,
        ``.converged``, ``.degenerate``, ``.reason``, ``.rmse`` and
        ``.inlier_fraction`` (:class:`lego_slam.icp.ICPResult`); default
        :func:`lego_slam.icp.icp`.  The fitness test passes when it converged,
        is not degenerate, gives no reason for distrust, and meets the two limits.
    target : callable, optional
        ``target(i) -> (M, 2)`` points to register onto for keyframe ``i``, in its
        frame (e.g. :func:`submap_points`); default ``points[i]``.

    Returns
    -------
    Matcher
        Registers scan ``j`` (source) onto scan ``i`` (target), so the transform
        is the pose of ``j`` in the frame of ``i``.

    Notes
    -----
    With the kit's ICP (``icp`` not given) each target is prepared once
    (:class:`lego_slam.icp.ICPTarget`: KD-tree and normals) and reused by the
    first registration, the wide one and its refinement, and by later candidates
    of the same keyframe while its target points stay the same.
    """
    kit = icp is None
    if kit:
        from lego_slam.icp import icp  # the ICP stage loads scipy; only needed when no icp is given
    cfg = config or LoopMatchConfig()
    floor = (
        np.zeros((3, 3)) if cfg.covariance_floor is None else np.asarray(cfg.covariance_floor, dtype=float)
    )
    if floor.shape != (3, 3):
        raise PoseGraphError(f"covariance_floor must be 3x3, got shape {floor.shape}")
    icp_cfg, wide_cfg = cfg.icp, cfg.wide_icp
    prepared = None
    if kit:
        prepared = _TargetCache(points, target)

    def verdict(res) -> tuple[FloatArray, bool]:
        T = getattr(res, "T", None)
        T = np.asarray(res.transform if T is None else T, dtype=float)
        if not np.all(np.isfinite(res.covariance)):  # too few correspondences: a failed match, not an error
            return T, False
        ok = bool(getattr(res, "converged", True)) and not bool(getattr(res, "degenerate", False))
        ok &= not getattr(res, "reason", "")
        if cfg.max_rmse is not None:
            ok &= float(res.rmse) <= cfg.max_rmse
        ok &= float(getattr(res, "inlier_fraction", 1.0)) >= cfg.min_inlier_fraction
        return T, bool(ok)

    def match(i: int, j: int, guess: FloatArray):
        if prepared is None:
            dst = dst_wide = points[i] if target is None else target(i)
        else:
            dst, dst_wide = prepared(i, (icp_cfg, wide_cfg))
        res = icp(points[j], dst, init=guess, config=icp_cfg)
        T, ok = verdict(res)
        if not ok and wide_cfg is not None:  # drifted further than the ICP's basin: widen, then refine
            wide = icp(points[j], dst_wide, init=guess, config=wide_cfg)
            if np.all(np.isfinite(wide.covariance)):
                res = icp(points[j], dst, init=matrix_to_se2(verdict(wide)[0]), config=icp_cfg)
                T, ok = verdict(res)
        if not np.all(np.isfinite(res.covariance)):
            return matrix_to_se2(T), np.eye(3), False
        info = information_from_covariance(
            np.asarray(res.covariance, dtype=float) + floor, min_variance=cfg.min_variance
        )
        return matrix_to_se2(T), info, ok

    return match


class _TargetCache:
    """Prepared ICP targets of the keyframes (:class:`lego_slam.icp.ICPTarget`), the most recent few kept.

    A keyframe's target is built again when its points changed (a submap after the
    graph was optimised) or when an ICP setting asks for other normals, so every
    registration sees the target a fresh :class:`~lego_slam.icp.ICPTarget` would be.

    Parameters
    ----------
    points : sequence of (M_k, 2) float — each keyframe's points in its frame, metres
    target : callable or None — ``target(i) -> (M, 2)`` points of keyframe ``i`` (default ``points[i]``)
    size : int — targets kept
    """

    def __init__(self, points: Sequence[ArrayLike], target: Callable | None, size: int = 32) -> None:
        self.points, self.target, self.size = points, target, size
        self.kept: OrderedDict = OrderedDict()

    def __call__(self, i: int, configs: Sequence[ICPConfig | None]) -> list:
        """The prepared targets of keyframe ``i`` for each ICP setting in ``configs`` (points taken now)."""
        from lego_slam.icp import ICPConfig, ICPTarget  # loads scipy: the kit matcher only

        pts = self.points[i] if self.target is None else self.target(i)
        pts = np.ascontiguousarray(np.asarray(pts, dtype=float).reshape(-1, 2))
        out = []
        for cfg in configs:
            c = cfg or ICPConfig()
            key = (i, c.normal_k, c.normal_radius, c.normal_flatness)
            hit = self.kept.get(key)
            if hit is None or not np.array_equal(hit.points, pts):
                hit = ICPTarget(pts)
                self.kept[key] = hit
            self.kept.move_to_end(key)
            out.append(hit)
        while len(self.kept) > self.size:
            self.kept.popitem(last=False)
        return out
