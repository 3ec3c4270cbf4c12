"""Co-visibility graph of markers and a spanning-tree initialisation of the map.

Two markers seen in the same frame give a measurement of their relative pose
``T_a_b = inv(T_cam_a) · T_cam_b`` from the two single-marker poses.  Each
such co-sighting is weighted by a quality proxy: a single-marker pose's
error grows with the square of its distance (pixels per metre shrink as
``1/d``, the tilt is seen through the foreshortening, ``∝ 1/d`` again), and an
IPPE-ambiguous pose may be the wrong one of its two solutions::

    σ_i ≈ d_i² / (f · s) · (10 if ambiguous else 1)      w = 1 / (σ_a² + σ_b²)

The co-sightings of an edge are fused robustly (the ones within 5 cm and 5°
of the edge's medoid, weighted); the edge costs ``1 / Σw``.  The minimum
spanning tree over those costs keeps, for each marker, the most reliable
chain to the root marker, and the initial map composes the fused relative
poses along it.  This is only the starting point of :mod:`.bundle`.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial.transform import Rotation

from ..core.geometry import invert_transform, make_transform, rotation_angle
from .observe import Observations


@dataclass
class CovisibilityGraph:
    """Markers as nodes, co-sightings as edges.

    Attributes
    ----------
    ids : (K,) int — node ``k`` is marker ``ids[k]``
    edges : (E, 2) int — node pairs ``a < b``
    relative : (E, 4, 4) float — fused ``T_a_b`` (marker ``b`` in marker ``a``'s frame)
    weight : (E,) float — summed quality of the co-sightings kept
    count : (E,) int — co-sightings of each edge (all of them)
    """

    ids: np.ndarray
    edges: np.ndarray
    relative: np.ndarray
    weight: np.ndarray
    count: np.ndarray

    def components(self) -> list[np.ndarray]:
        """Marker ids of each connected component, largest first."""
        k = len(self.ids)
        m = coo_matrix((np.ones(len(self.edges)), (self.edges[:, 0], self.edges[:, 1])), shape=(k, k))
        n, lab = connected_components(m, directed=False)
        comps = [self.ids[lab == c] for c in range(n)]
        return sorted(comps, key=len, reverse=True)


def sighting_sigma(obs: Observations) -> np.ndarray:
    """(M,) quality proxy σ of each single-marker pose (see the module docstring), metres."""
    d = np.linalg.norm(obs.T_cam_m[:, :3, 3], axis=1)
    f = 0.5 * (obs.camera.K[0, 0] + obs.camera.K[1, 1])
    return d**2 / (f * obs.size) * np.where(obs.ambiguous, 10.0, 1.0)


def _fuse(rel: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted robust mean of relative poses (N, 4, 4) → ((4, 4), weight kept)."""
    t = rel[:, :3, 3]
    R = rel[:, :3, :3]
    if len(rel) > 2:
        # medoid: the sample with the smallest summed distance to the others
        dt = np.linalg.norm(t[:, None] - t[None], axis=2)
        dr = rotation_angle(np.einsum("aji,bjk->abik", R, R))
        med = int(np.argmin((dt / 0.05 + np.degrees(dr) / 5.0).sum(1)))
        keep = (dt[med] < 0.05) & (np.degrees(dr[med]) < 5.0)
    else:
        keep = np.ones(len(rel), bool)
    wk = w[keep]
    tm = (wk[:, None] * t[keep]).sum(0) / wk.sum()
    Rm = Rotation.from_matrix(R[keep]).mean(weights=wk).as_matrix()
    return make_transform(Rm, tm), float(wk.sum())


def covisibility_graph(obs: Observations) -> CovisibilityGraph:
    """Build the graph from every pair of distinct markers seen in the same frame."""
    ids = obs.marker_ids
    node = {int(i): k for k, i in enumerate(ids)}
    sigma = sighting_sigma(obs)
    pairs: dict[tuple[int, int], list[tuple[int, int]]] = defaultdict(list)
    starts = np.searchsorted(obs.frame, np.arange(obs.n_frames + 1))
    for f in range(obs.n_frames):
        idx = range(starts[f], starts[f + 1])
        for i in idx:
            for j in idx:
                a, b = node[int(obs.ids[i])], node[int(obs.ids[j])]
                if a < b:
                    pairs[(a, b)].append((i, j))
    edges, rel, weight, count = [], [], [], []
    for (a, b), ij in sorted(pairs.items()):
        ij = np.array(ij)
        Ta = obs.T_cam_m[ij[:, 0]]
        Tb = obs.T_cam_m[ij[:, 1]]
        r = np.einsum("nij,njk->nik", np.linalg.inv(Ta), Tb)
        w = 1.0 / (sigma[ij[:, 0]] ** 2 + sigma[ij[:, 1]] ** 2)
        T, wk = _fuse(r, w)
        edges.append((a, b))
        rel.append(T)
        weight.append(wk)
        count.append(len(ij))
    e = len(edges)
    return CovisibilityGraph(
        ids,
        np.array(edges, dtype=int).reshape(e, 2),
        np.array(rel, dtype=float).reshape(e, 4, 4),
        np.array(weight, dtype=float),
        np.array(count, dtype=int),
    )


def spanning_tree_map(graph: CovisibilityGraph, root: int) -> dict[int, np.ndarray]:
    """Initial ``T_root_m`` of every marker connected to ``root`` (composed along the MST).

    Markers not connected to ``root`` are left out.
    """
    k = len(graph.ids)
    node = {int(i): n for n, i in enumerate(graph.ids)}
    cost = 1.0 / np.maximum(graph.weight, 1e-12)
    m = coo_matrix((cost, (graph.edges[:, 0], graph.edges[:, 1])), shape=(k, k)).tocsr()
    tree = minimum_spanning_tree(m)
    tree = tree + tree.T
    order, parent = breadth_first_order(tree, node[int(root)], directed=False)
    rel = {}
    for (a, b), T in zip(graph.edges.tolist(), graph.relative):
        rel[(a, b)] = T
        rel[(b, a)] = invert_transform(T)
    poses = {node[int(root)]: np.eye(4)}
    for n in order[1:]:
        p = int(parent[n])
        poses[int(n)] = poses[p] @ rel[(p, int(n))]
    return {int(graph.ids[n]): T for n, T in poses.items()}
