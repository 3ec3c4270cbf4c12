"""``lego-slam evaluate`` on TUM files: numbers, JSON, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.core.errors import TrajectoryError
from lego_slam.evaluation import Trajectory, ate, read_tum, rpe, write_tum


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


@pytest.fixture
def short(tmp_path):
    """A 0.49 m arc (shorter than the default RPE delta of 1 m) and an estimate 3 cm off."""
    t = np.arange(0, 5, 0.1)
    gt = np.column_stack([0.3 * np.cos(t / 3), 0.3 * np.sin(t / 3), t / 3 + np.pi / 2])
    pg, pe = tmp_path / "gt.tum", tmp_path / "est.tum"
    write_tum(pg, Trajectory.from_se2(t, gt, name="gt"))
    write_tum(pe, Trajectory.from_se2(t, gt + [0.03, 0.0, 0.0], name="est"))
    return pg, pe


def test_evaluate_shorter_than_delta_prints_ate_and_skips_rpe(short, capsys):
    pg, pe = short
    assert main(["evaluate", str(pe), str(pg), "--gt", str(pg), "--align", "none"]) == 0
    out = capsys.readouterr().out
    assert "ATE (none): rmse 0.0300 m" in out
    note = (
        "  RPE skipped: the reference spans 0.49 m where it overlaps the estimate, less than --delta 1 m; "
        "give a smaller --delta or --delta-unit frames"
    )
    assert out.count(note + "\n") == 2  # both estimates
    assert "RPE trans" not in out and "ATE RMSE" in out  # the table leaves RPE out
    assert main(["evaluate", str(pe), "--gt", str(pg), "--align", "none", "--json"]) == 0
    e = json.loads(capsys.readouterr().out)["estimates"][0]
    assert e["rpe"] is None and e["rpe_skipped"] == note.strip()
    assert e["ate"]["translation_m"]["rmse"] == pytest.approx(0.03, abs=1e-9)
    # a delta the reference covers gives the RPE again: a constant offset has no relative error
    assert main(["evaluate", str(pe), "--gt", str(pg), "--align", "none", "--delta", "0.2"]) == 0
    assert "RPE (delta 0.2 m): translation rmse 0.0000 m, rotation rmse 0.000 deg (2 pairs)" in (
        capsys.readouterr().out
    )


def test_rpe_too_long_delta_suggests_a_smaller_one(short):
    pg, pe = short
    with pytest.raises(
        TrajectoryError, match=r"spans 0\.490 m\); use a smaller delta, below 0\.49 m, or the unit 'frames'"
    ):
        rpe(read_tum(pe), read_tum(pg), delta=1.0)


def test_evaluate_bad_delta_and_plot_folder_are_one_line(files, tmp_path, capsys):
    pg, pe = files
    folder = tmp_path / "plots"
    folder.mkdir()
    for argv, message in (
        (["--delta", "0"], "--delta must be a finite positive number, got 0"),
        (["--delta", "2.5", "--delta-unit", "frames"], "--delta must be a whole number with --delta-unit frames, got 2.5"),
        (["--plot", str(folder)], f"{folder}: is a folder; give a file name"),
    ):  # fmt: skip
        assert main(["evaluate", str(pe), "--gt", str(pg), *argv]) == 2
        assert capsys.readouterr().err.strip() == f"lego-slam evaluate: error: {message}"
    assert list(folder.iterdir()) == []
