"""lego_slam.viz.trajectories: the uncertainty plot's legend and colours, colours chosen by the caller."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.colors import to_rgba

from lego_slam.core.trajectory import Trajectory
from lego_slam.viz.style import COLOURS
from lego_slam.viz.trajectories import plot_heading_errors, plot_uncertainty


def _straight(n: int = 50) -> tuple[np.ndarray, np.ndarray]:
    poses = np.column_stack([np.linspace(0.0, 2.0, n), np.zeros(n), np.zeros(n)])
    covs = np.array([np.diag([1e-4 * k + 1e-6, 4e-4 * k + 1e-6, 1e-5 * k]) for k in range(n)])
    return poses, covs


def test_uncertainty_plot_names_path_ellipses_and_particles_in_metres():
    poses, covs = _straight()
    clouds = [np.random.default_rng(k).normal(poses[k], 0.01, (20, 3)) for k in (0, 25, 49)]
    fig = plot_uncertainty(poses, covs, every=10, particles=clouds, label="wheel odometry")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["sampled particles (motion model)", "wheel odometry", "2σ ellipse (linearised)"]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    path = next(line for line in ax.lines if line.get_label() == "wheel odometry")
    assert to_rgba(path.get_color()) == to_rgba(COLOURS["odometry"])
    ellipses = [line for line in ax.lines if len(line.get_xdata()) == 64]
    assert len(ellipses) == 6  # poses 0, 10, 20, 30, 40 and the last one


def test_uncertainty_plot_without_particles_has_no_particle_entry():
    poses, covs = _straight()
    fig = plot_uncertainty(poses, covs, every=100)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["odometry", "2σ ellipse (linearised)"]


def test_heading_errors_take_the_callers_colours():
    t = np.linspace(0.0, 10.0, 101)
    ref = Trajectory.from_se2(t, np.column_stack([t, np.zeros_like(t), 0.01 * t]), name="truth")
    a = Trajectory.from_se2(t, np.column_stack([t, np.zeros_like(t), 0.02 * t]), name="wheels A")
    b = Trajectory.from_se2(t, np.column_stack([t, np.zeros_like(t), 0.03 * t]), name="wheels B")
    fig = plot_heading_errors([a, b], ref, colours=["#fdae6b", COLOURS["odometry"]])
    drawn = [line.get_color() for line in fig.axes[0].lines if line.get_label().startswith("wheels")]
    assert drawn == ["#fdae6b", COLOURS["odometry"]]
