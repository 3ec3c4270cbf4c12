"""``lego-slam icp``: TUM output, config file, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.core import data
from lego_slam.core.errors import ConfigError
from lego_slam.core.trajectory import read_tum
from lego_slam.icp import ICPConfig


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lego_slam", "icp", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_cli_writes_trajectory_and_config(shared_data, tmp_path):
    bag = shared_data("rosbag1/laser_scan_matcher_demo.bag")
    out, cfg = tmp_path / "traj.tum", tmp_path / "cfg.json"
    p = _run(
        str(bag),
        "--out",
        str(out),
        "--method",
        "p2p",
        "--mode",
        "scan2scan",
        "--quiet",
        "--save-config",
        str(cfg),
        "--json",
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    traj = read_tum(out)
    assert len(traj) == summary["scans"] == 360
    assert summary["fallbacks"] == 0 and summary["mean_rmse_m"] < 0.03
    saved = json.loads(cfg.read_text())
    assert saved["mode"] == "scan2scan" and saved["icp"]["method"] == "p2p"
    assert np.all(np.diff(traj.stamps) > 0)


@pytest.mark.slow
def test_cli_bad_input_one_line_and_exit_2(tmp_path):
    p = _run(str(tmp_path / "missing.bag"), "--out", str(tmp_path / "t.tum"), "--quiet")
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "missing.bag" in p.stderr
    assert not (tmp_path / "t.tum").exists()


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--max-distance", "-1", "--max-distance must be positive, got -1"),
        ("--max-iterations", "0", "--max-iterations must be at least 1, got 0"),
        ("--voxel", "-1", "--voxel must be a finite number >= 0, got -1"),
    ],
)
def test_cli_out_of_range_option_is_one_line_exit_2(tmp_path, capsys, option, value, message):
    out = tmp_path / "t.tum"
    assert main(["icp", str(data.path("bags/room_loop")), "--out", str(out), "--quiet", option, value]) == 2
    assert capsys.readouterr().err.strip() == f"lego-slam icp: error: {message}"
    assert not out.exists()


@pytest.mark.slow
def test_cli_turns_a_plain_valueerror_of_the_config_into_one_line(tmp_path, capsys, monkeypatch):
    from lego_slam.icp.odometry import LidarOdometryConfig

    def refuse(cls, name):
        raise ValueError("LidarOdometryConfig.submap_keyframes must be >= 1")

    monkeypatch.setattr(LidarOdometryConfig, "preset", classmethod(refuse))
    out = tmp_path / "t.tum"
    assert main(["icp", str(data.path("bags/room_loop")), "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == (
        "lego-slam icp: error: LidarOdometryConfig.submap_keyframes must be >= 1"
    )
    assert not out.exists()


def test_cli_out_is_a_folder_refused_before_the_work(tmp_path, capsys):
    folder = tmp_path / "emptydir"
    folder.mkdir()
    assert main(["icp", str(data.path("bags/room_loop")), "--out", str(folder), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"lego-slam icp: error: {folder}: is a folder; give a file name"
    assert list(folder.iterdir()) == []


def test_icp_config_range_errors_are_config_errors_and_still_value_errors():
    with pytest.raises(ConfigError, match="max_distance must be positive, got -1"):
        ICPConfig(max_distance=-1.0)
    with pytest.raises(ValueError, match="max_iterations must be >= 1, got 0"):
        ICPConfig(max_iterations=0)
