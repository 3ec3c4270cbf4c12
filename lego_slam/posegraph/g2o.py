"""Read and write 2D pose graphs in the g2o text format.

Lines understood (whitespace separated; blank lines and ``#`` comments skipped)::

    VERTEX_SE2 id x y theta
    EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33
    FIX id [id ...]

``I..`` is the upper triangle of the information matrix over ``(dx, dy, dtheta)``,
row by row.  An edge between consecutive vertex ids (``j == i + 1``) is read as
an odometry edge, any other as a loop closure (g2o itself does not record the
difference).  Floats are written with Python's shortest round-trip repr, so
``read_g2o(write_g2o(g))`` reproduces every number exactly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lego_slam.core.atomic import write_text

from .graph import PoseGraph, PoseGraphError

__all__ = ["read_g2o", "write_g2o", "format_g2o"]

_IU = np.triu_indices(3)


def _floats(tokens: list[str], where: str, what: str) -> list[float]:
    try:
        vals = [float(t) for t in tokens]
    except ValueError:
        raise PoseGraphError(
            f"{where}: {what} has a field that is not a number: {' '.join(tokens)}"
        ) from None
    if not all(np.isfinite(vals)):
        raise PoseGraphError(f"{where}: {what} has NaN or inf: {' '.join(tokens)}")
    return vals


def _int(token: str, where: str, what: str) -> int:
    try:
        return int(token)
    except ValueError:
        raise PoseGraphError(f"{where}: {what} id {token!r} is not an integer") from None


def read_g2o(path: str | os.PathLike[str]) -> PoseGraph:
    """Load a 2D g2o file into a :class:`PoseGraph`.

    Vertices become nodes in file order (``node_ids`` keeps the g2o ids);
    ``FIX`` lines fix nodes.  A file without ``FIX`` leaves the gauge to the
    optimiser (it holds the first node).

    Raises
    ------
    PoseGraphError
        Missing file, unsupported line types, wrong field counts, non-numeric
        fields, duplicate vertex ids, edges to unknown vertices, or an information
        matrix that is not positive semi-definite — naming the file and line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise PoseGraphError(f"{path}: cannot read g2o file ({exc.strerror or exc})") from None
    g = PoseGraph()
    index: dict[int, int] = {}
    pending_fix: list[tuple[int, str]] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tok = line.split()
        tag, where = tok[0], f"{path}:{lineno}"
        if tag == "VERTEX_SE2":
            if len(tok) != 5:
                raise PoseGraphError(
                    f"{where}: VERTEX_SE2 needs 'id x y theta' (4 fields), got {len(tok) - 1}"
                )
            vid = _int(tok[1], where, "vertex")
            if vid in index:
                raise PoseGraphError(f"{where}: duplicate vertex id {vid}")
            index[vid] = g.add_node(_floats(tok[2:5], where, "VERTEX_SE2"), node_id=vid)
        elif tag == "EDGE_SE2":
            if len(tok) != 12:
                raise PoseGraphError(
                    f"{where}: EDGE_SE2 needs 'i j dx dy dtheta' and 6 information entries "
                    f"(11 fields), got {len(tok) - 1}"
                )
            a, b = _int(tok[1], where, "edge"), _int(tok[2], where, "edge")
            for v in (a, b):
                if v not in index:
                    raise PoseGraphError(f"{where}: edge refers to vertex {v}, not defined before this line")
            z = _floats(tok[3:6], where, "EDGE_SE2")
            om = np.zeros((3, 3))
            om[_IU] = _floats(tok[6:12], where, "EDGE_SE2 information")
            om = om + np.triu(om, 1).T
            kind = "odometry" if b == a + 1 else "loop"
            try:
                g.add_edge(index[a], index[b], z, om, kind=kind)
            except PoseGraphError as exc:
                raise PoseGraphError(f"{where}: {exc}") from None
        elif tag == "FIX":
            if len(tok) < 2:
                raise PoseGraphError(f"{where}: FIX needs at least one vertex id")
            pending_fix += [(_int(t, where, "FIX"), where) for t in tok[1:]]
        else:
            raise PoseGraphError(
                f"{where}: unsupported g2o element {tag!r} (only VERTEX_SE2, EDGE_SE2 and FIX are read)"
            )
    for vid, where in pending_fix:
        if vid not in index:
            raise PoseGraphError(f"{where}: FIX refers to unknown vertex {vid}")
        g.fix(index[vid])
    if g.n_nodes == 0:
        raise PoseGraphError(f"{path}: no VERTEX_SE2 lines: not a 2D g2o pose graph")
    return g


def format_g2o(graph: PoseGraph) -> str:
    """The g2o text of ``graph`` (vertices, edges, then one ``FIX`` line if any node is fixed)."""
    ids = graph.node_ids
    out = [f"VERTEX_SE2 {ids[k]} {p[0]!r} {p[1]!r} {p[2]!r}" for k, p in enumerate(graph.poses.tolist())]
    for e in graph.edges:
        if not e.enabled:
            continue
        info = " ".join(repr(float(v)) for v in e.information[_IU])
        z = " ".join(repr(float(v)) for v in e.z)
        out.append(f"EDGE_SE2 {ids[e.i]} {ids[e.j]} {z} {info}")
    if graph.fixed:
        out.append("FIX " + " ".join(str(ids[k]) for k in sorted(graph.fixed)))
    return "\n".join(out) + "\n"


def write_g2o(path: str | os.PathLike[str], graph: PoseGraph) -> Path:
    """Write ``graph`` to ``path`` atomically (disabled edges are left out); returns the path."""
    return write_text(path, format_g2o(graph))
