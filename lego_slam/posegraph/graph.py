"""SE(2) pose graph: keyframe poses (nodes) tied by relative-pose measurements (edges).

Conventions
-----------
* A node holds the pose ``x_i = [x, y, yaw]`` (metres, metres, radians) of a
  keyframe in the map frame.  Nodes are numbered ``0 .. N-1`` in insertion
  order; ``node_ids`` keeps the caller's (e.g. g2o) identifiers.
* An edge ``(i, j)`` holds the measured relative pose ``z_ij`` — the pose of
  node ``j`` in the frame of node ``i``, ``inverse(x_i) ⊕ x_j`` for perfect
  poses — and its 3×3 information matrix ``Ω`` (inverse covariance) over
  ``[dx, dy, dyaw]`` (the g2o and GTSAM ``Pose2`` ordering).
* The error of an edge is ``e_ij = t2v(Z_ij⁻¹ (X_i⁻¹ X_j))`` with the angle
  wrapped, and ``χ² = Σ e_ijᵀ Ω_ij e_ij``.
* Fixed nodes remove the gauge freedom (a pose graph only knows relative
  poses); with none fixed the optimiser holds the first node.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lego_slam.core.errors import PoseGraphError
from lego_slam.core.geometry import compose, relative, wrap_angle
from lego_slam.core.trajectory import Trajectory

__all__ = [
    "EDGE_KINDS",
    "Edge",
    "EdgeArrays",
    "PoseGraph",
    "PoseGraphError",
    "information_from_covariance",
]

FloatArray = NDArray[np.float64]
EDGE_KINDS = ("odometry", "loop")


def information_from_covariance(
    covariance: ArrayLike, *, min_variance: float = 1e-12, max_variance: float = 1e12
) -> FloatArray:
    """Information matrix ``Ω = Σ⁻¹`` of a 3×3 covariance, guarded against bad input.

    The covariance is symmetrised and its eigenvalues clipped to
    ``[min_variance, max_variance]`` before inversion, so a degenerate ICP
    covariance (zero spread along a corridor, or a tiny residual) gives a
    finite, symmetric positive-definite information matrix.

    Parameters
    ----------
    covariance : (3, 3) float
        Covariance of ``[dx, dy, dyaw]`` (m², m·rad, rad²).
    min_variance, max_variance : float
        Eigenvalue clip (so the information is at most ``1 / min_variance``).

    Returns
    -------
    (3, 3) float
        Symmetric positive-definite information matrix.

    Raises
    ------
    PoseGraphError
        Wrong shape, NaN/inf entries, or a covariance with a clearly negative eigenvalue.

    Examples
    --------
    >>> information_from_covariance(np.diag([0.01, 0.04, 0.0025])).diagonal().round(6).tolist()
    [100.0, 25.0, 400.0]
    """
    cov = np.asarray(covariance, dtype=float)
    if cov.shape != (3, 3):
        raise PoseGraphError(f"covariance must be 3x3, got shape {cov.shape}")
    if not np.all(np.isfinite(cov)):
        raise PoseGraphError(f"covariance has NaN or inf entries: {cov.tolist()}")
    cov = 0.5 * (cov + cov.T)
    w, v = np.linalg.eigh(cov)
    if w[0] < -1e-9 * max(1.0, abs(w[-1])):
        raise PoseGraphError(f"covariance is not positive semi-definite (eigenvalues {w.tolist()})")
    w = np.clip(w, min_variance, max_variance)
    info = (v / w) @ v.T
    return 0.5 * (info + info.T)


def _check_information(info: ArrayLike) -> FloatArray:
    om = np.asarray(info, dtype=float)
    if om.shape != (3, 3):
        raise PoseGraphError(f"information matrix must be 3x3, got shape {om.shape}")
    if not np.all(np.isfinite(om)):
        raise PoseGraphError(f"information matrix has NaN or inf entries: {om.tolist()}")
    if not np.allclose(om, om.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(om).max())):
        raise PoseGraphError(f"information matrix is not symmetric: {om.tolist()}")
    om = 0.5 * (om + om.T)
    if np.linalg.eigvalsh(om)[0] < -1e-9 * max(1.0, np.abs(om).max()):
        raise PoseGraphError(f"information matrix is not positive semi-definite: {om.tolist()}")
    return om


def _information(information: ArrayLike | None, covariance: ArrayLike | None) -> ArrayLike | None:
    """The information matrix of an edge given by its information, its covariance or neither."""
    if information is not None and covariance is not None:
        raise PoseGraphError("give either information or covariance, not both")
    if covariance is not None:
        return information_from_covariance(covariance)
    return information


@dataclass
class Edge:
    """One relative-pose constraint.

    Attributes
    ----------
    i, j : int
        Node indices: the measurement is the pose of ``j`` in the frame of ``i``.
    z : (3,) float
        Measured relative pose ``[dx, dy, dyaw]`` (metres, radians).
    information : (3, 3) float
        Information matrix over ``[dx, dy, dyaw]``.
    kind : str
        ``"odometry"`` (sequential, trusted) or ``"loop"`` (loop closure).
    robust : bool
        A robust kernel applies to this edge (default: loop edges only).
    enabled : bool
        Disabled edges are kept in the graph but ignored by the optimiser.
    """

    i: int
    j: int
    z: FloatArray
    information: FloatArray
    kind: str = "odometry"
    robust: bool = False
    enabled: bool = True


@dataclass
class EdgeArrays:
    """The enabled edges of a graph stacked for vectorised evaluation (``E`` edges)."""

    i: NDArray[np.int64]  # (E,)
    j: NDArray[np.int64]  # (E,)
    z: FloatArray  # (E, 3)
    information: FloatArray  # (E, 3, 3)
    robust: NDArray[np.bool_]  # (E,)
    loop: NDArray[np.bool_]  # (E,)
    index: NDArray[np.int64]  # (E,) position of each row in ``PoseGraph.edges``
    enabled: NDArray[np.bool_]  # (E,)


@dataclass
class PoseGraph:
    """An SE(2) pose graph.

    Build it with :meth:`add_node`, :meth:`add_odometry_edge` and
    :meth:`add_loop_edge`; optimise it with :func:`lego_slam.posegraph.optimize`.

    Examples
    --------
    >>> g = PoseGraph()
    >>> a = g.add_node([0.0, 0.0, 0.0])
    >>> b = g.add_node([1.0, 0.1, 0.0])
    >>> _ = g.add_odometry_edge(a, b, [1.0, 0.0, 0.0], information=np.eye(3))
    >>> round(g.chi2(), 6)
    0.01
    """

    poses_list: list[FloatArray] = field(default_factory=list)
    stamps_list: list[float] = field(default_factory=list)
    scan_indices_list: list[int] = field(default_factory=list)
    node_ids: list[int] = field(default_factory=list)
    _id_index: dict[int, int] = field(default_factory=dict, repr=False)
    edges: list[Edge] = field(default_factory=list)
    fixed: set[int] = field(default_factory=set)

    # ------------------------------------------------------------------ nodes
    @property
    def n_nodes(self) -> int:
        return len(self.poses_list)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def poses(self) -> FloatArray:
        """``(N, 3)`` node poses ``[x, y, yaw]`` in the map frame (a copy)."""
        if not self.poses_list:
            return np.zeros((0, 3))
        return np.array(self.poses_list, dtype=float)

    @property
    def stamps(self) -> FloatArray:
        """``(N,)`` node stamps in seconds (NaN where none was given)."""
        return np.array(self.stamps_list, dtype=float)

    @property
    def scan_indices(self) -> NDArray[np.int64]:
        """``(N,)`` index of each keyframe's scan in its recording (-1 where none)."""
        return np.array(self.scan_indices_list, dtype=np.int64)

    def add_node(
        self,
        pose: ArrayLike,
        *,
        stamp: float | None = None,
        scan_index: int | None = None,
        node_id: int | None = None,
        fixed: bool = False,
    ) -> int:
        """Append a node and return its index.

        Parameters
        ----------
        pose : (3,) float
            Initial guess ``[x, y, yaw]`` in the map frame.
        stamp : float, optional
            Time of the keyframe, seconds.
        scan_index : int, optional
            Index of the keyframe's scan in its recording.
        node_id : int, optional
            External identifier (g2o vertex id); defaults to the index.
        fixed : bool
            Hold this node during optimisation (gauge).
        """
        p = np.asarray(pose, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise PoseGraphError(f"node pose must be 3 finite numbers [x, y, yaw], got {p.tolist()}")
        p = p.copy()
        p[2] = wrap_angle(p[2])
        idx = self.n_nodes
        nid = idx if node_id is None else int(node_id)
        if nid in self._id_index:
            raise PoseGraphError(f"duplicate node id {nid}")
        self.poses_list.append(p)
        self.stamps_list.append(np.nan if stamp is None else float(stamp))
        self.scan_indices_list.append(-1 if scan_index is None else int(scan_index))
        self.node_ids.append(nid)
        self._id_index[nid] = idx
        if fixed:
            self.fixed.add(idx)
        return idx

    def fix(self, i: int, fixed: bool = True) -> None:
        """Hold (or release) node ``i`` during optimisation."""
        self._check_node(i)
        if fixed:
            self.fixed.add(int(i))
        else:
            self.fixed.discard(int(i))

    def set_poses(self, poses: ArrayLike) -> None:
        """Replace every node pose (e.g. with an optimiser's result), shape ``(N, 3)``."""
        p = np.asarray(poses, dtype=float)
        if p.shape != (self.n_nodes, 3) or not np.all(np.isfinite(p)):
            raise PoseGraphError(f"poses must be finite with shape ({self.n_nodes}, 3), got {p.shape}")
        p = p.copy()
        p[:, 2] = wrap_angle(p[:, 2])
        self.poses_list = list(p)

    def index_of(self, node_id: int) -> int:
        """Index of the node with external id ``node_id``."""
        try:
            return self._id_index[int(node_id)]
        except KeyError:
            raise PoseGraphError(f"no node with id {node_id}") from None

    def _check_node(self, i: int) -> None:
        if not 0 <= int(i) < self.n_nodes:
            raise PoseGraphError(f"node index {i} out of range (graph has {self.n_nodes} nodes)")

    # ------------------------------------------------------------------ edges
    def add_edge(
        self,
        i: int,
        j: int,
        z: ArrayLike,
        information: ArrayLike | None = None,
        *,
        kind: str = "odometry",
        robust: bool | None = None,
    ) -> int:
        """Append an (enabled) edge and return its index.

        Parameters
        ----------
        i, j : int
            Node indices (``j`` is measured in the frame of ``i``).
        z : (3,) float
            Relative pose ``[dx, dy, dyaw]`` of ``j`` in the frame of ``i``.
        information : (3, 3) float, optional
            Information matrix (identity if not given).  From a covariance:
            :func:`information_from_covariance`, or the ``covariance`` argument of
            :meth:`add_odometry_edge` and :meth:`add_loop_edge`.
        kind : {"odometry", "loop"}
        robust : bool, optional
            Whether a robust kernel applies; default ``kind == "loop"``.

        Disable an edge later with ``graph.edges[k].enabled = False``.
        """
        self._check_node(i)
        self._check_node(j)
        if int(i) == int(j):
            raise PoseGraphError(f"edge from node {i} to itself")
        if kind not in EDGE_KINDS:
            raise PoseGraphError(f"edge kind must be one of {EDGE_KINDS}, got {kind!r}")
        zz = np.asarray(z, dtype=float).reshape(-1)
        if zz.shape != (3,) or not np.all(np.isfinite(zz)):
            raise PoseGraphError(f"edge measurement must be 3 finite numbers, got {zz.tolist()}")
        om = np.eye(3) if information is None else _check_information(information)
        zz = zz.copy()
        zz[2] = wrap_angle(zz[2])
        robust = kind == "loop" if robust is None else robust
        self.edges.append(Edge(int(i), int(j), zz, om, kind, bool(robust)))
        return len(self.edges) - 1

    def add_odometry_edge(self, i: int, j: int, z: ArrayLike, information=None, *, covariance=None) -> int:
        """Append a sequential (odometry / scan-matching) edge; no robust kernel.

        Give ``information`` or ``covariance`` (turned into information by
        :func:`information_from_covariance`), or neither (identity).
        """
        om = _information(information, covariance)
        return self.add_edge(i, j, z, om, kind="odometry", robust=False)

    def add_loop_edge(
        self, i: int, j: int, z: ArrayLike, information=None, *, covariance=None, robust: bool = True
    ) -> int:
        """Append a loop-closure edge; robust kernels apply to it by default.

        ``information`` / ``covariance`` as in :meth:`add_odometry_edge`.
        """
        om = _information(information, covariance)
        return self.add_edge(i, j, z, om, kind="loop", robust=robust)

    def edge_arrays(self, *, include_disabled: bool = False) -> EdgeArrays:
        """Stack the enabled (or all) edges into arrays for vectorised evaluation."""
        idx = np.array([k for k, e in enumerate(self.edges) if e.enabled or include_disabled], dtype=np.int64)
        es = [self.edges[k] for k in idx]
        return EdgeArrays(
            i=np.array([e.i for e in es], dtype=np.int64),
            j=np.array([e.j for e in es], dtype=np.int64),
            z=np.array([e.z for e in es], dtype=float).reshape(-1, 3),
            information=np.array([e.information for e in es], dtype=float).reshape(-1, 3, 3),
            robust=np.array([e.robust for e in es], dtype=bool),
            loop=np.array([e.kind == "loop" for e in es], dtype=bool),
            index=idx,
            enabled=np.array([e.enabled for e in es], dtype=bool),
        )

    # ------------------------------------------------------------------ evaluation
    def errors(self, poses: ArrayLike | None = None) -> FloatArray:
        """``(E, 3)`` errors ``t2v(Z⁻¹ X_i⁻¹ X_j)`` of the enabled edges at ``poses`` (default: the nodes)."""
        ea = self.edge_arrays()
        p = self.poses if poses is None else np.asarray(poses, dtype=float)
        return edge_errors(p, ea.i, ea.j, ea.z)

    def chi2(self, poses: ArrayLike | None = None) -> float:
        """``Σ eᵀ Ω e`` over the enabled edges (no robust kernel)."""
        ea = self.edge_arrays()
        e = self.errors(poses)
        return float(np.einsum("ea,eab,eb->", e, ea.information, e))

    def trajectory(self, poses: ArrayLike | None = None, *, name: str = "posegraph"):
        """The keyframe poses as a :class:`lego_slam.core.trajectory.Trajectory` (frame ``map``).

        Parameters
        ----------
        poses : (N, 3) float, optional
            E.g. an optimiser's ``result.poses`` (default: the node poses).

        Raises
        ------
        PoseGraphError
            A node has no stamp.
        """
        t = self.stamps
        if len(t) == 0 or not np.all(np.isfinite(t)):
            raise PoseGraphError("every node needs a stamp to make a trajectory (add_node(..., stamp=t))")
        p = self.poses if poses is None else np.asarray(poses, dtype=float)
        return Trajectory.from_se2(t, p, name=name)

    def copy(self) -> PoseGraph:
        """A deep copy (edits to it leave this graph alone)."""
        return copy.deepcopy(self)

    def odometry_chain(self) -> FloatArray:
        """``(N, 3)`` poses obtained by composing the odometry edges from node 0 (dead reckoning).

        Nodes not reached through odometry edges keep their current pose.
        """
        p = self.poses
        for e in self.edges:
            if e.kind == "odometry" and e.enabled and e.j == e.i + 1:
                p[e.j] = compose(p[e.i], e.z)
        return p


def edge_errors(poses: FloatArray, i: NDArray, j: NDArray, z: FloatArray) -> FloatArray:
    """``(E, 3)`` standard SE(2) errors ``t2v(Z⁻¹ (X_i⁻¹ X_j))`` with the angle wrapped."""
    return relative(z, relative(poses[i], poses[j])) if len(i) else np.zeros((0, 3))
