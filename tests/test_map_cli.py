"""``lego-slam map``: out-of-range options and a folder at ``--out`` are one line, exit 2, nothing written."""

from __future__ import annotations

import pytest

from lego_slam.cli import main
from lego_slam.core import data


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--max-range", "-1"], "--max-range must be positive, got -1"),
        (["--max-range", "0"], "--max-range must be positive, got 0"),
        (["--clear-range", "-0.5"], "--clear-range must be zero or positive, got -0.5"),
        (["--resolution", "0"], "--resolution must be a finite positive number, got 0"),
        (["--size", "20", "-1"], "--size must be a finite positive number, got -1"),
    ],
)
def test_bad_values_are_one_line_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "room.yaml"
    assert main(["map", str(data.path("bags/room_loop")), "--out", str(out), "--quiet", *argv]) == 2
    assert capsys.readouterr().err.strip() == f"lego-slam map: error: {message}"
    assert list(tmp_path.iterdir()) == []


def test_out_and_bag_of_the_wrong_kind_are_refused_first(tmp_path, capsys):
    folder = tmp_path / "maps"
    folder.mkdir()
    bag = str(data.path("bags/room_loop"))
    assert main(["map", bag, "--out", str(folder), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"lego-slam map: error: {folder}: is a folder; give a file name"
    note = tmp_path / "note.txt"
    note.write_text("keep")
    assert main(["map", bag, "--out", str(tmp_path / "m.yaml"), "--bag", str(note), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"lego-slam map: error: {note}: is a file; give a folder name"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["maps", "note.txt"] and note.read_text() == "keep"
    assert list(folder.iterdir()) == []
