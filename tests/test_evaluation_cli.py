"""``lego-slam evaluate`` on TUM files: numbers, JSON, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.evaluation import Trajectory, ate, read_tum, write_tum


@pytest.fixture
def files(tmp_path):
    t = np.arange(0, 20, 0.1)
    gt = np.column_stack([np.cos(t / 3), np.sin(t / 3), t / 3 + np.pi / 2])
    est = gt + [0.05, -0.02, 0.01]
    pg, pe = tmp_path / "gt.tum", tmp_path / "est.tum"
    write_tum(pg, Trajectory.from_se2(t, gt, name="gt"))
    write_tum(pe, Trajectory.from_se2(t, est, name="est"))
    return pg, pe


def test_evaluate_prints_and_json_match_the_library(files, capsys):
    pg, pe = files
    assert main(["evaluate", str(pe), "--gt", str(pg), "--align", "none"]) == 0
    text = capsys.readouterr().out
    assert "ATE (none): rmse 0.0539 m" in text  # hypot(0.05, 0.02)
    assert main(["evaluate", str(pe), "--gt", str(pg), "--align", "se2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    want = ate(read_tum(pe), read_tum(pg), align="se2").translation.rmse
    assert d["estimates"][0]["ate"]["translation_m"]["rmse"] == pytest.approx(want, abs=1e-12)
    assert d["estimates"][0]["rpe"]["settings"]["pairs_from"] == "reference"


def test_evaluate_relations_and_table(files, tmp_path, capsys):
    pg, pe = files
    rel = tmp_path / "r.relations"
    rel.write_text("0.0 1.0 0.3 0.0 0 0 0 0.333333\n")
    assert main(["evaluate", str(pe), str(pg), "--relations", str(rel), "--gt", str(pg)]) == 0
    out = capsys.readouterr().out
    assert "relations (1)" in out and "trajectory" in out  # comparison table for two inputs


def test_evaluate_errors_are_one_line(files, tmp_path, capsys):
    pg, pe = files
    late = tmp_path / "late.tum"
    tr = read_tum(pe)
    write_tum(late, Trajectory(tr.stamps + 1e4, tr.positions, tr.quaternions))
    for argv in (
        ["evaluate", str(late), "--gt", str(pg)],
        ["evaluate", str(tmp_path / "missing.tum"), "--gt", str(pg)],
        ["evaluate", str(pe)],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and err.startswith("lego-slam evaluate: error:")
