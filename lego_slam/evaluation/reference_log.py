"""A corrected log as a reference: relations from another system's poses for the same scans.

Public benchmarks ship corrected logs next to the raw ones — for Intel,
``intel-corrected.log.gz`` holds 910 of the raw log's 13,631 scans with the
poses GMapping estimated for them, stamped relative to the start.  That is no
ground truth, but it is a reference the kit can be measured against in the
way of Kümmerle et al. 2009:

1. :func:`match_scans` finds each corrected scan in the raw log by its ranges
   (identical readings, rounded to ``decimals``; a scan's 180 ranges do not repeat);
2. :func:`reference_relations` turns consecutive matched scans into relations
   ``(t1, t2, motion)`` at the raw log's own stamps, the motion being the
   reference's pose at ``t2`` in the frame of its pose at ``t1``;
3. :func:`lego_slam.evaluation.relations_error` scores any trajectory of the raw
   log on them.

Examples
--------
>>> import numpy as np
>>> from types import SimpleNamespace as NS
>>> raw = NS(ranges=np.array([[1.0, 2.0], [1.5, 2.5], [3.0, 1.0]]), stamps=np.array([10.0, 11.0, 12.0]))
>>> ref = NS(ranges=raw.ranges[[0, 2]], stamps=np.array([0.0, 2.0]), poses=np.array([[0, 0, 0], [1.0, 0, np.pi / 2]]))
>>> match_scans(ref, raw).tolist()
[0, 2]
>>> rel = reference_relations(ref, raw)
>>> rel.t1.tolist(), rel.t2.tolist(), rel.motion.round(3).tolist()
([10.0], [12.0], [[1.0, 0.0, 1.571]])
"""

from __future__ import annotations

import numpy as np

from ..core.errors import RecordingError
from ..core.geometry import relative
from . import Relations

__all__ = ["match_scans", "reference_pairs", "reference_relations"]


def _key(ranges: np.ndarray, decimals: int) -> bytes:
    return np.round(np.asarray(ranges, dtype=float) * 10**decimals).astype(np.int64).tobytes()


def match_scans(reference, scans, *, decimals: int = 2) -> np.ndarray:
    """Index into ``scans`` of every scan of ``reference`` with identical ranges (−1: not found).

    Parameters
    ----------
    reference, scans : ScanStream-like — ``.ranges (K, B)`` and ``(N, B)``, metres
    decimals : int — ranges are compared rounded to this many decimals of a metre

    Raises
    ------
    RecordingError
        The beam counts differ, or a reference scan matches several raw scans.
    """
    ref = np.asarray(reference.ranges)
    raw = np.asarray(scans.ranges)
    if ref.shape[1:] != raw.shape[1:]:
        raise RecordingError(f"reference scans have {ref.shape[1:]} beams, the log {raw.shape[1:]}")
    where: dict[bytes, int] = {}
    repeated: set[bytes] = set()
    for i, r in enumerate(raw):
        k = _key(r, decimals)
        if k in where:
            repeated.add(k)
        where.setdefault(k, i)
    out = np.full(len(ref), -1, dtype=np.int64)
    for j, r in enumerate(ref):
        k = _key(r, decimals)
        if k in repeated:
            raise RecordingError(f"reference scan {j} matches several scans of the log; cannot pair it")
        out[j] = where.get(k, -1)
    return out


def reference_relations(reference, scans, *, step: int = 1, source: str = "") -> Relations:
    """Relations between matched reference scans ``k`` and ``k + step``, at the log's stamps.

    Parameters
    ----------
    reference : ScanStream-like with ``.poses (K, 3)`` — the corrected poses ``[x, y, yaw]``
    scans : ScanStream-like with ``.stamps (N,)`` — the raw log
    step : int — pair each matched reference scan with the ``step``-th next one
    source : str — name for reports

    Raises
    ------
    RecordingError
        Fewer than two reference scans were found in the log.
    """
    idx = match_scans(reference, scans)
    ok = np.flatnonzero(idx >= 0)
    if len(ok) <= step:
        raise RecordingError(f"only {len(ok)} reference scans found in the log; need more than {step}")
    a, b = ok[:-step], ok[step:]
    poses = np.asarray(reference.poses, dtype=float)
    t = np.asarray(scans.stamps, dtype=float)
    motion = relative(poses[a], poses[b])
    return Relations(t[idx[a]], t[idx[b]], motion, np.zeros((len(a), 3)), source or "reference log")


def reference_pairs(
    reference, scans, *, distance: float | None = None, interval: float | None = None
) -> Relations:
    """Relations between matched reference scans a path ``distance`` or a time ``interval`` apart.

    Each matched reference scan is paired with the first later one at least
    ``distance`` metres further along the reference path (e.g. 1 m: local
    accuracy) or at least ``interval`` seconds later by the raw log's stamps
    (e.g. 100 s: consistency over loops).  Give exactly one of the two.

    Parameters
    ----------
    reference : ScanStream-like with ``.ranges``, ``.poses (K, 3)``
    scans : ScanStream-like with ``.ranges``, ``.stamps (N,)`` — the raw log
    distance, interval : float, optional — metres / seconds

    Raises
    ------
    RecordingError
        Neither or both limits given, or no pair found.
    """
    if (distance is None) == (interval is None):
        raise RecordingError("reference_pairs needs exactly one of distance and interval")
    idx = match_scans(reference, scans)
    ok = np.flatnonzero(idx >= 0)
    poses = np.asarray(reference.poses, dtype=float)[ok]
    t = np.asarray(scans.stamps, dtype=float)[idx[ok]]
    order = np.argsort(t, kind="stable")
    poses, t = poses[order], t[order]
    if distance is not None:
        key = np.r_[0.0, np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))]
        step = float(distance)
    else:
        key, step = t, float(interval)
    a = np.arange(len(t))
    b = np.searchsorted(key, key + step, side="left")
    keep = b < len(t)
    a, b = a[keep], b[keep]
    if not len(a):
        raise RecordingError(f"no pair of reference scans {step:g} apart among {len(t)} found in the log")
    what = f"{step:g} m apart" if distance is not None else f"{step:g} s apart"
    return Relations(
        t[a], t[b], relative(poses[a], poses[b]), np.zeros((len(a), 3)), f"reference pairs {what}"
    )
