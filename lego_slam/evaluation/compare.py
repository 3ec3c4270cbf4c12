"""Side-by-side comparison of several trajectories against one reference.

``compare([odom, icp, slam], reference=gt)`` runs ATE, RPE and drift on
each estimate with the same settings and returns a :class:`Comparison`:
a list of rows (one dict per estimate) that prints as a plain-text or
Markdown table and serialises with ``to_dict()``.  With ``relations=`` the
Kümmerle relation errors are added (and no reference trajectory is needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from ..core.errors import TrajectoryError
from ..core.trajectory import Trajectory
from .association import AssociationConfig
from .metrics import ate, drift, rpe
from .relations import Relations, relations_error

#: column key → (header, format)
COLUMNS: dict[str, tuple[str, str]] = {
    "name": ("trajectory", "{}"),
    "poses": ("poses", "{:d}"),
    "path_m": ("path [m]", "{:.2f}"),
    "ate_rmse_m": ("ATE RMSE [m]", "{:.4f}"),
    "ate_max_m": ("ATE max [m]", "{:.4f}"),
    "ate_rot_rmse_deg": ("ATE rot RMSE [deg]", "{:.2f}"),
    "rpe_trans_rmse_m": ("RPE trans RMSE [m]", "{:.4f}"),
    "rpe_rot_rmse_deg": ("RPE rot RMSE [deg]", "{:.3f}"),
    "drift_percent": ("drift [% of path]", "{:.2f}"),
    "final_heading_deg": ("final heading err [deg]", "{:+.2f}"),
    "rel_trans": ("relations trans [m]", "{:.4f} ± {:.4f}"),
    "rel_rot": ("relations rot [deg]", "{:.3f} ± {:.3f}"),
}


@dataclass
class Comparison:
    """Rows of metrics, one per estimate, plus the settings used.

    Attributes
    ----------
    rows : list of dict
        Keys from :data:`COLUMNS`; ``rel_trans``/``rel_rot`` are ``(mean, std)``.
    settings : dict
    results : dict
        ``name → {"ate": ATEResult, "rpe": RPEResult, "drift": DriftResult, "relations": ...}``.
    """

    rows: list[dict]
    settings: dict
    results: dict = field(default_factory=dict, repr=False)

    def columns(self) -> list[str]:
        return [k for k in COLUMNS if any(k in r for r in self.rows)]

    def _cells(self) -> tuple[list[str], list[list[str]]]:
        cols = self.columns()
        head = [COLUMNS[k][0] for k in cols]
        body = []
        for r in self.rows:
            line = []
            for k in cols:
                v = r.get(k)
                if v is None:
                    line.append("—")
                elif isinstance(v, tuple):
                    line.append(COLUMNS[k][1].format(*v))
                else:
                    line.append(COLUMNS[k][1].format(v))
            body.append(line)
        return head, body

    def to_markdown(self) -> str:
        """A GitHub-flavoured Markdown table."""
        head, body = self._cells()
        out = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]
        out += ["| " + " | ".join(b) + " |" for b in body]
        return "\n".join(out)

    def to_text(self) -> str:
        """A fixed-width plain-text table."""
        head, body = self._cells()
        w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
        lines = ["  ".join(h.ljust(w[i]) for i, h in enumerate(head))]
        lines.append("  ".join("-" * x for x in w))
        lines += ["  ".join(c.ljust(w[i]) for i, c in enumerate(b)) for b in body]
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_text()

    def to_dict(self) -> dict:
        rows = []
        for r in self.rows:
            d = {}
            for k, v in r.items():
                if isinstance(v, tuple):
                    d[k + "_mean"], d[k + "_std"] = v
                else:
                    d[k] = v
            rows.append(d)
        return {"settings": dict(self.settings), "rows": rows}


def compare(
    estimates: Sequence[Trajectory],
    reference: Trajectory | None = None,
    *,
    relations: Relations | None = None,
    align: str = "se3",
    rpe_delta: float | None = 1.0,
    rpe_unit: str = "m",
    method: str = "interpolate",
    max_dt: float = 0.02,
    max_gap: float = 1.0,
) -> Comparison:
    """Evaluate every estimate with the same settings.

    Parameters
    ----------
    estimates : sequence of Trajectory
        Named (``.name``) estimates; unnamed ones are called ``estimate 1``, ...
    reference : Trajectory, optional
        Ground truth for ATE, RPE (``rpe_delta`` ``rpe_unit``; ``None`` skips it) and drift.
    relations : Relations, optional
        Reference relations for the Kümmerle metric.
    align, method, max_dt, max_gap
        As in :func:`~lego_slam.evaluation.metrics.ate`.

    Raises
    ------
    TrajectoryError
        No estimate, neither a reference nor relations, or a metric failing on an estimate.
    """
    if not estimates:
        raise TrajectoryError("compare: no estimate given")
    if reference is None and relations is None:
        raise TrajectoryError("compare: give a reference trajectory, relations, or both")
    assoc = {"method": method, "max_dt": max_dt, "max_gap": max_gap}
    association = AssociationConfig(**assoc)
    rows, results = [], {}
    for k, est in enumerate(estimates, 1):
        name = est.name or f"estimate {k}"
        est = est.with_name(name)
        row: dict = {"name": name, "poses": len(est), "path_m": est.path_length}
        res: dict = {}
        if reference is not None:
            a = ate(est, reference, align=align, association=association)
            d = drift(est, reference, association=association)
            row.update(
                ate_rmse_m=a.translation.rmse,
                ate_max_m=a.translation.max,
                ate_rot_rmse_deg=a.rotation.rmse,
                drift_percent=d.drift_percent,
                final_heading_deg=d.final_heading_error_deg,
            )
            res.update(ate=a, drift=d)
            if rpe_delta is not None:
                r = rpe(est, reference, delta=rpe_delta, unit=rpe_unit, association=association)
                row.update(rpe_trans_rmse_m=r.translation.rmse, rpe_rot_rmse_deg=r.rotation.rmse)
                res["rpe"] = r
        if relations is not None:
            rr = relations_error(est, relations)
            row.update(rel_trans=(rr.trans_mean, rr.trans_std), rel_rot=(rr.rot_mean_deg, rr.rot_std_deg))
            res["relations"] = rr
        rows.append(row)
        results[name] = res
    settings = {
        "reference": reference.name if reference is not None else None,
        "relations": relations.source if relations is not None else None,
        "align": align,
        "rpe_delta": rpe_delta,
        "rpe_unit": rpe_unit,
        **assoc,
    }
    return Comparison(rows, settings, results)
