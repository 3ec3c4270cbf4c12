"""``lego-slam icp``: TUM output, config file, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from lego_slam.trajectory import read_tum


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lego_slam", "icp", *args], capture_output=True, text=True)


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


def test_cli_bad_input_one_line_and_exit_2(tmp_path):
    p = _run(str(tmp_path / "missing.bag"), "--out", str(tmp_path / "t.tum"), "--quiet")
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "missing.bag" in p.stderr
    assert not (tmp_path / "t.tum").exists()
