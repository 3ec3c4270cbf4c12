"""``lego-slam calibrate``: out-of-range options and a folder at ``--out`` are one line, exit 2, nothing written.

The calibration itself is tested in ``tests/test_calibration.py``.
"""

from __future__ import annotations

from lego_slam.cli import main
from lego_slam.core import data


def test_bad_values_and_a_folder_out_are_one_line(tmp_path, capsys):
    images = str(data.path("calibration/chessboard"))
    folder = tmp_path / "cal"
    folder.mkdir()
    out = tmp_path / "camera.yaml"
    for argv, message in (
        (["--out", str(out), "--min-views", "0"], "--min-views must be at least 1, got 0"),
        (
            ["--out", str(out), "--reject-factor", "-1"],
            "--reject-factor must be a finite number >= 0, got -1",
        ),
        (["--out", str(folder)], f"{folder}: is a folder; give a file name"),
        (["--out", str(out), "--coverage", str(folder)], f"{folder}: is a folder; give a file name"),
    ):
        assert main(["calibrate", images, "--board", "chessboard:9x6:0.025", *argv]) == 2
        assert capsys.readouterr().err.strip() == f"lego-slam calibrate: error: {message}"
    assert [p.name for p in tmp_path.iterdir()] == ["cal"] and list(folder.iterdir()) == []
