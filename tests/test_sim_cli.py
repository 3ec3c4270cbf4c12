"""``lego-slam simulate``: out-of-range options are one line and exit 2, nothing written; the frame-rate override."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.cli import main
from lego_slam.core import data
from lego_slam.core.errors import ConfigError
from lego_slam.sim.scenarios import make_scenario
from lego_slam.sim.world import load_world


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seed", "-1"], "--seed must be at least 0, got -1"),
        (["--camera-fps", "-5"], "--camera-fps must be a finite positive number, got -5"),
        (["--camera-fps", "0"], "--camera-fps must be a finite positive number, got 0"),
        (["--scenario", "calibration", "--seed", "-3"], "--seed must be at least 0, got -3"),
    ],
)
def test_bad_values_are_one_line_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "bag"
    assert main(["simulate", "--scenario", "short", "--quiet", "--out", str(out), *argv]) == 2
    assert capsys.readouterr().err.strip() == f"lego-slam simulate: error: {message}"
    assert not out.exists()


def test_camera_fps_override_is_kept_and_zero_is_refused():
    world = load_world(data.path("worlds/room.yaml"))
    rng = np.random.default_rng(0)
    assert make_scenario(world, "short", rng).camera_fps == 5.0
    assert make_scenario(world, "spin", rng).camera_fps == 15.0
    assert make_scenario(world, "spin", rng, camera_fps=2.5).camera_fps == 2.5
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="camera_fps must be a finite positive frame rate"):
            make_scenario(world, "short", rng, camera_fps=bad)
