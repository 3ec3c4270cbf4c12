"""The relations metric of Kümmerle et al. (2009), "On measuring the accuracy of SLAM algorithms".

Instead of comparing absolute poses (which needs a global ground truth and
an alignment), the metric compares *relative motions*: for every relation
``(t1, t2, δ_ref)`` of a hand-verified set, the estimate's motion
``δ_est = pose(t1)⁻¹ ⊕ pose(t2)`` (in the frame of the pose at ``t1``) is
compared with ``δ_ref``.  Per relation

* translational error ``|t(δ_est) − t(δ_ref)|`` (metres),
* rotational error ``|wrap(yaw(δ_est) − yaw(δ_ref))|`` (degrees),

and the result is their mean ± standard deviation (population, ``ddof=0``)
over all relations; the squared-error variant (mean of the squares) is
reported too.

Relation files (e.g. ``aces.relations``): one line ``t1 t2 x y z roll pitch
yaw`` per relation, seconds, metres, radians.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import geometry as geo
from ..core.errors import TrajectoryError
from ..core.trajectory import Trajectory
from .association import nearest_indices


@dataclass(frozen=True)
class Relations:
    """A set of reference relations.

    Attributes
    ----------
    t1, t2 : (M,) float, seconds
    motion : (M, 3) float — ``[x, y, yaw]`` of the pose at ``t2`` in the frame of the pose at ``t1``
    z_rp : (M, 3) float — ``[z, roll, pitch]`` as in the file (zero for planar logs)
    source : str
    """

    t1: np.ndarray
    t2: np.ndarray
    motion: np.ndarray
    z_rp: np.ndarray = field(repr=False)
    source: str = ""

    def __len__(self) -> int:
        return len(self.t1)


def read_relations(path: str | os.PathLike[str]) -> Relations:
    """Read a relations file (``t1 t2 x y z roll pitch yaw`` per line, ``#`` comments).

    Raises
    ------
    TrajectoryError
        Missing file, malformed line (named by number), non-finite values or no relation.
    """
    path = Path(path)
    if not path.is_file():
        raise TrajectoryError(f"{path}: no such relations file")
    rows = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != 8:
            raise TrajectoryError(
                f"{path}:{lineno}: expected 8 fields 't1 t2 x y z roll pitch yaw', got {len(parts)}"
            )
        try:
            row = [float(v) for v in parts]
        except ValueError:
            raise TrajectoryError(f"{path}:{lineno}: not a number in {s!r}") from None
        if not np.all(np.isfinite(row)):
            raise TrajectoryError(f"{path}:{lineno}: NaN or inf in {s!r}")
        rows.append(row)
    if not rows:
        raise TrajectoryError(f"{path}: no relations")
    d = np.array(rows)
    return Relations(d[:, 0], d[:, 1], d[:, [2, 3, 7]], d[:, 4:7], str(path))


@dataclass(frozen=True)
class RelationsResult:
    """Relation errors of one estimate.

    Attributes
    ----------
    trans_mean, trans_std : float, metres
    rot_mean_deg, rot_std_deg : float, degrees
    trans_sq_mean : float, m² — mean squared translational error
    rot_sq_mean_deg2 : float, deg²
    n : int — relations scored
    n_missing : int — relations whose stamps had no pose (skipped)
    errors, rot_errors_deg : (n,) float — per relation
    """

    name: str
    n: int
    n_missing: int
    trans_mean: float
    trans_std: float
    rot_mean_deg: float
    rot_std_deg: float
    trans_sq_mean: float
    rot_sq_mean_deg2: float
    trans_max: float
    rot_max_deg: float
    settings: dict
    errors: np.ndarray = field(repr=False)
    rot_errors_deg: np.ndarray = field(repr=False)

    def to_dict(self, *, per_relation: bool = False) -> dict:
        d = {
            k: getattr(self, k)
            for k in (
                "name",
                "n",
                "n_missing",
                "trans_mean",
                "trans_std",
                "rot_mean_deg",
                "rot_std_deg",
                "trans_sq_mean",
                "rot_sq_mean_deg2",
                "trans_max",
                "rot_max_deg",
            )
        }
        d["metric"] = "relations"
        d["settings"] = dict(self.settings)
        if per_relation:
            d["errors_m"] = self.errors.tolist()
            d["rot_errors_deg"] = self.rot_errors_deg.tolist()
        return d


def _poses_at(traj: Trajectory, t: np.ndarray, method: str, max_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """SE(2) poses of ``traj`` at times ``t`` and a mask of the times that had one."""
    se2 = traj.se2
    out = np.full((len(t), 3), np.nan)
    if method == "nearest":
        it, ip = nearest_indices(t, traj.stamps, max_dt)
        out[it] = se2[ip]
        ok = np.zeros(len(t), bool)
        ok[it] = True
        return out, ok
    ok = (t >= traj.stamps[0]) & (t <= traj.stamps[-1])
    if ok.any():
        out[ok] = traj.interpolate(t[ok]).se2
    return out, ok


def relations_error(
    est: Trajectory,
    relations: Relations,
    *,
    method: str = "nearest",
    max_dt: float = 1e-3,
    allow_missing: bool = False,
) -> RelationsResult:
    """Score ``est`` with the relations metric.

    Parameters
    ----------
    est : Trajectory
        Estimated poses (planar: ``x, y, yaw`` are used).
    relations : Relations
    method : {"nearest", "interpolate"}
        How poses at ``t1``/``t2`` are found: the pose within ``max_dt``
        seconds (relations are usually defined at the log's own scan stamps),
        or interpolated.
    allow_missing : bool
        Skip relations without a pose instead of raising.

    Raises
    ------
    TrajectoryError
        Bad trajectory, or (unless ``allow_missing``) relation stamps without a
        pose; the message counts them and shows the first.
    """
    if method not in ("nearest", "interpolate"):
        raise TrajectoryError(f"unknown relation matching {method!r}; use 'nearest' or 'interpolate'")
    name = est.name or "estimate"
    est.validate(source=f"estimate {name!r}")
    p1, ok1 = _poses_at(est, relations.t1, method, max_dt)
    p2, ok2 = _poses_at(est, relations.t2, method, max_dt)
    ok = ok1 & ok2
    n_missing = int((~ok).sum())
    if n_missing and not allow_missing:
        k = int(np.argmax(~ok))
        raise TrajectoryError(
            f"{n_missing} of {len(relations)} relations of {relations.source or 'relations'} have no pose "
            f"of {name!r} (first: t1={relations.t1[k]:.6f} t2={relations.t2[k]:.6f} s, "
            f"{method} within {max_dt} s; trajectory spans {est.stamps[0]:.6f}..{est.stamps[-1]:.6f} s)"
        )
    if not ok.any():
        raise TrajectoryError(f"no relation of {relations.source or 'relations'} matches {name!r} in time")
    d_est = geo.relative(p1[ok], p2[ok])
    d_ref = relations.motion[ok]
    te = np.linalg.norm(d_est[:, :2] - d_ref[:, :2], axis=1)
    re_ = np.degrees(np.abs(geo.wrap_angle(d_est[:, 2] - d_ref[:, 2])))
    settings = {"method": method, "max_dt": max_dt, "relations": relations.source}
    return RelationsResult(
        name,
        int(ok.sum()),
        n_missing,
        float(te.mean()),
        float(te.std()),
        float(re_.mean()),
        float(re_.std()),
        float(np.mean(te**2)),
        float(np.mean(re_**2)),
        float(te.max()),
        float(re_.max()),
        settings,
        te,
        re_,
    )
