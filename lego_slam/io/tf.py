"""A small TF buffer: static and dynamic transforms of a recording, looked up at a time.

Frames form a tree (each child has one parent), as in ROS ``tf2``.  Edges
hold ``T_parent_child`` (4×4), either static or sampled over time; a lookup
walks both frames up to their common ancestor and composes the edges, with
dynamic edges interpolated at the requested time (linear in translation,
slerp in rotation).  Leading slashes of ROS 1 frame names are dropped.

Examples
--------
>>> import numpy as np
>>> from lego_slam.core.geometry import transform_from_se2
>>> tf = TFBuffer()
>>> tf.add_static("base_link", "laser", transform_from_se2([0.1, 0.0, 0.0]))
>>> tf.add_dynamic("odom", "base_link", [0.0, 1.0],
...                transform_from_se2([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
>>> T = tf.lookup("odom", "laser", 0.5)
>>> np.round(T[:3, 3], 6).tolist()
[0.6, 0.0, 0.0]
>>> tf.frames()
['base_link', 'laser', 'odom']
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import geometry as geo
from ..core.errors import RecordingError


def _norm(frame: str) -> str:
    return frame.lstrip("/")


@dataclass
class _Edge:
    parent: str
    static: bool
    stamps: np.ndarray  # (K,) seconds, sorted
    positions: np.ndarray  # (K, 3)
    quaternions: np.ndarray  # (K, 4) xyzw


class TFBuffer:
    """Transforms between the frames of a recording.

    Use :meth:`add_static` / :meth:`add_dynamic` to fill it (the readers do)
    and :meth:`lookup` to query ``T_target_source``.
    """

    def __init__(self, source: str = "") -> None:
        self.source = source
        self._edges: dict[str, _Edge] = {}

    # ---------------------------------------------------------------- filling
    def _check_parent(self, parent: str, child: str) -> None:
        old = self._edges.get(child)
        if old is not None and old.parent != parent:
            raise RecordingError(
                f"{self.source or 'tf'}: frame {child!r} has two parents ({old.parent!r} and {parent!r})"
            )
        if parent == child:
            raise RecordingError(f"{self.source or 'tf'}: transform from frame {child!r} to itself")

    def add_static(self, parent: str, child: str, T: np.ndarray) -> None:
        """Add (or replace) the static transform ``T_parent_child`` (4×4)."""
        parent, child = _norm(parent), _norm(child)
        self._check_parent(parent, child)
        p, q = geo.pos_quat_from_transform(np.asarray(T, dtype=float))
        self._edges[child] = _Edge(parent, True, np.zeros(1), p.reshape(1, 3), q.reshape(1, 4))

    def add_dynamic(self, parent: str, child: str, stamps, T) -> None:
        """Add samples ``T_parent_child`` ``(K, 4, 4)`` at ``stamps`` ``(K,)`` seconds.

        Samples are merged with earlier ones of the same edge and sorted by time.
        """
        parent, child = _norm(parent), _norm(child)
        self._check_parent(parent, child)
        stamps = np.asarray(stamps, dtype=float).reshape(-1)
        T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
        p, q = geo.pos_quat_from_transform(T)
        old = self._edges.get(child)
        if old is not None and not old.static:
            stamps = np.concatenate([old.stamps, stamps])
            p = np.concatenate([old.positions, p])
            q = np.concatenate([old.quaternions, q])
        order = np.argsort(stamps, kind="stable")
        self._edges[child] = _Edge(parent, False, stamps[order], p[order], q[order])

    # ---------------------------------------------------------------- queries
    def __len__(self) -> int:
        return len(self._edges)

    def frames(self) -> list[str]:
        """Every frame name that appears as a parent or a child, sorted."""
        names = set(self._edges)
        names.update(e.parent for e in self._edges.values())
        return sorted(names)

    def edges(self) -> list[tuple[str, str, bool, int]]:
        """``(parent, child, is_static, n_samples)`` of every edge, sorted by child."""
        return [(e.parent, c, e.static, len(e.stamps)) for c, e in sorted(self._edges.items())]

    def time_range(self, parent: str, child: str) -> tuple[float, float]:
        """First and last stamp of a dynamic edge (seconds)."""
        e = self._edges.get(_norm(child))
        if e is None or e.parent != _norm(parent) or e.static:
            raise RecordingError(f"{self.source or 'tf'}: no dynamic transform {parent!r} -> {child!r}")
        return float(e.stamps[0]), float(e.stamps[-1])

    def _chain(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
            if len(chain) > len(self._edges) + 1:
                raise RecordingError(f"{self.source or 'tf'}: the tf tree has a cycle through {frame!r}")
        return chain

    def _edge_at(self, child: str, t, tolerance: float) -> np.ndarray:
        """``T_parent_child`` at times ``t`` ``(M,)`` → ``(M, 4, 4)``."""
        e = self._edges[child]
        m = len(t)
        if e.static:
            return np.broadcast_to(geo.transform_from_pos_quat(e.positions[0], e.quaternions[0]), (m, 4, 4))
        if np.any(np.isnan(t)):
            raise RecordingError(
                f"{self.source or 'tf'}: {e.parent!r} -> {child!r} is a dynamic transform; "
                "pass the time t to lookup()"
            )
        lo, hi = e.stamps[0], e.stamps[-1]
        bad = (t < lo - tolerance) | (t > hi + tolerance)
        if np.any(bad):
            tb = float(t[bad][0])
            raise RecordingError(
                f"{self.source or 'tf'}: {e.parent!r} -> {child!r} is known from {lo:.6f} to {hi:.6f} s, "
                f"not at t = {tb:.6f} s (extrapolation)"
            )
        tc = np.clip(t, lo, hi)
        if len(e.stamps) == 1:
            pos = np.repeat(e.positions, m, axis=0)
            quat = np.repeat(e.quaternions, m, axis=0)
        else:
            i1 = np.clip(np.searchsorted(e.stamps, tc, side="right"), 1, len(e.stamps) - 1)
            i0 = i1 - 1
            dt = e.stamps[i1] - e.stamps[i0]
            with np.errstate(invalid="ignore", divide="ignore"):
                a = np.where(dt > 0, (tc - e.stamps[i0]) / dt, 0.0)
            pos = e.positions[i0] + a[:, None] * (e.positions[i1] - e.positions[i0])
            quat = geo.slerp(e.quaternions[i0], e.quaternions[i1], a)
        return geo.transform_from_pos_quat(pos, quat)

    def lookup(self, target_frame: str, source_frame: str, t=None, *, tolerance: float = 0.0) -> np.ndarray:
        """Transform ``T_target_source`` mapping points of ``source_frame`` into ``target_frame``.

        Parameters
        ----------
        target_frame, source_frame : str
        t : float, (M,) array or None
            Time(s) in seconds.  None: only static edges may lie between the frames.
        tolerance : float
            Seconds a dynamic edge may be held constant beyond its first/last sample.

        Returns
        -------
        (4, 4) float64, or (M, 4, 4) for an array ``t``.
        """
        target, source = _norm(target_frame), _norm(source_frame)
        scalar = t is None or np.ndim(t) == 0
        tt = (
            np.array([np.nan if t is None else t], dtype=float)
            if scalar
            else np.asarray(t, float).reshape(-1)
        )
        for f in (target, source):
            if f not in self._edges and f not in {e.parent for e in self._edges.values()}:
                raise RecordingError(
                    f"{self.source or 'tf'}: unknown frame {f!r}; frames: {', '.join(self.frames()) or '(none)'}"
                )
        cs, ct = self._chain(source), self._chain(target)
        common = next((f for f in cs if f in ct), None)
        if common is None:
            raise RecordingError(
                f"{self.source or 'tf'}: frames {target!r} and {source!r} are not connected "
                f"(roots {ct[-1]!r} and {cs[-1]!r})"
            )
        T_common_source = self._up(cs, common, tt, tolerance)
        T_common_target = self._up(ct, common, tt, tolerance)
        out = geo.invert_transform(T_common_target) @ T_common_source
        return out[0] if scalar else out

    def _up(self, chain: list[str], common: str, t: np.ndarray, tolerance: float) -> np.ndarray:
        T = np.broadcast_to(np.eye(4), (len(t), 4, 4)).copy()
        for child in chain[: chain.index(common)]:
            T = self._edge_at(child, t, tolerance) @ T
        return T

    def __repr__(self) -> str:
        n_static = sum(e.static for e in self._edges.values())
        return f"TFBuffer({len(self.frames())} frames, {n_static} static, {len(self._edges) - n_static} dynamic edges)"
