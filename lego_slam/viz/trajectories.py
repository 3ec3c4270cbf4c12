"""Plots of trajectories, their errors, and odometry uncertainty.

Every function returns a :class:`matplotlib.figure.Figure` (or draws into a
given ``ax`` and returns its figure); none calls ``plt.show()``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core import geometry as geo
from ..core.trajectory import Trajectory
from ..evaluation.alignment import fit_alignment
from ..evaluation.association import associate
from .style import COLOURS, colour_of, colours_of


def _axes(ax=None, figsize=(6.0, 5.0)):
    if ax is not None:
        return ax.figure, ax
    from matplotlib.figure import Figure  # matplotlib: slow to import

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def plot_trajectories(
    estimates: Sequence[Trajectory],
    reference: Trajectory | None = None,
    *,
    align: str | None = "se2",
    ax=None,
    title: str = "",
):
    """Top view (x, y in metres) of several estimates against one reference.

    Parameters
    ----------
    estimates : sequence of Trajectory
    reference : Trajectory, optional
        Drawn in black; with ``align`` each estimate is aligned to it first
        (see :func:`lego_slam.evaluation.ate`); ``align=None`` draws as given.
    """
    fig, ax = _axes(ax)
    if reference is not None:
        ax.plot(
            *reference.positions[:, :2].T,
            "-",
            color=COLOURS["truth"],
            lw=2,
            label=reference.name or "reference",
        )
    colours = colours_of([est.name for est in estimates])
    for k, est in enumerate(estimates):
        shown = est
        if reference is not None and align not in (None, "none"):
            a = associate(est, reference)
            shown = fit_alignment(a.est, a.ref, align).apply(est)
        ax.plot(
            *shown.positions[:, :2].T, "-", lw=1.2, color=colours[k], label=est.name or f"estimate {k + 1}"
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def plot_errors_over_time(results: Sequence, *, ax=None, ylabel: str = "ATE [m]", colours=None):
    """Per-pose ATE (``ATEResult.stamps`` vs ``.errors``) of several results, one line each.

    ``colours``: one matplotlib colour per result (default: :func:`lego_slam.viz.style.colours_of` of the names).
    """
    fig, ax = _axes(ax, (7.0, 3.5))
    colours = colours_of([r.name for r in results]) if colours is None else list(colours)
    for r, colour in zip(results, colours, strict=True):
        ax.plot(r.stamps - r.stamps[0], r.errors, color=colour, label=r.name or "estimate")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig


def plot_relation_errors(results: Sequence, *, bins: int = 50, ax=None):
    """Histograms of per-relation translational errors (``RelationsResult.errors``)."""
    fig, ax = _axes(ax, (6.0, 3.5))
    hi = max(float(np.max(r.errors)) for r in results)
    edges = np.linspace(0.0, hi, bins + 1)
    for r, colour in zip(results, colours_of([r.name for r in results]), strict=True):
        ax.hist(
            r.errors, bins=edges, histtype="step", color=colour, label=f"{r.name}: {r.trans_mean:.3f} m mean"
        )
    ax.set_xlabel("translational relation error [m]")
    ax.set_ylabel("relations")
    ax.legend(loc="best", fontsize="small")
    return fig


def covariance_ellipse(mean: np.ndarray, cov: np.ndarray, n_sigma: float = 2.0, n: int = 64) -> np.ndarray:
    """``(n, 2)`` outline of the ``n_sigma`` ellipse of a 2×2 position covariance around ``mean``."""
    w, V = np.linalg.eigh(np.asarray(cov, dtype=float)[:2, :2])
    w = np.sqrt(np.clip(w, 0.0, None))
    a = np.linspace(0.0, 2 * np.pi, n)
    circle = np.stack([np.cos(a), np.sin(a)], -1)
    return np.asarray(mean, dtype=float)[:2] + n_sigma * (circle * w) @ V.T


def plot_uncertainty(
    poses: np.ndarray,
    covariances: np.ndarray,
    *,
    every: int = 20,
    n_sigma: float = 2.0,
    particles: Sequence[np.ndarray] | None = None,
    ax=None,
    label: str = "odometry",
):
    """A planar path ``(N, 3)`` with ``n_sigma`` position ellipses of ``covariances`` ``(N, 3, 3)``.

    The path takes the colour of its kind (:func:`lego_slam.viz.style.colour_of`
    of ``label``, odometry's orange by default), the ellipses are dark grey
    and the particles light grey; a legend names all three. Axes in metres.

    Parameters
    ----------
    poses : (N, 3) float
        ``[x, y, yaw]`` of the mean path, metres and radians.
    covariances : (N, 3, 3) float
        Covariance of each pose; its position block gives the ellipses.
    every : int
        Draw an ellipse every ``every``-th pose (and at the last one).
    n_sigma : float
        Size of the ellipses in standard deviations.
    particles : list of (P, 3) float, optional
        Sample clouds (e.g. from :func:`lego_slam.odometry.propagate_particles`)
        drawn as dots — the "banana" distributions.
    label : str
        Name of the path in the legend and the title.
    """
    fig, ax = _axes(ax)
    poses = np.asarray(poses, dtype=float)
    if particles is not None:
        for k, cloud in enumerate(particles):
            cloud = np.asarray(cloud)
            ax.plot(
                cloud[:, 0],
                cloud[:, 1],
                ".",
                ms=1.5,
                color="0.6",
                alpha=0.6,
                label="sampled particles (motion model)" if k == 0 else None,
            )
    ax.plot(poses[:, 0], poses[:, 1], "-", color=colour_of(label, COLOURS["odometry"]), lw=1.5, label=label)
    shown = sorted(set(range(0, len(poses), max(1, every))) | {len(poses) - 1})
    for n, k in enumerate(shown):
        e = covariance_ellipse(poses[k], covariances[k], n_sigma)
        ax.plot(
            e[:, 0],
            e[:, 1],
            "-",
            color="0.15",
            lw=0.9,
            label=f"{n_sigma:g}σ ellipse (linearised)" if n == 0 else None,
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small", markerscale=6)
    ax.set_title(f"{label}: {n_sigma:g}σ position uncertainty")
    return fig


def plot_heading_errors(estimates: Sequence[Trajectory], reference: Trajectory, *, ax=None, colours=None):
    """Heading error (degrees, estimate − reference, wrapped) over time after aligning the first poses.

    ``colours``: one matplotlib colour per estimate (default: :func:`lego_slam.viz.style.colours_of` of the names).
    """
    fig, ax = _axes(ax, (7.0, 3.5))
    colours = colours_of([est.name for est in estimates]) if colours is None else list(colours)
    for k, (est, colour) in enumerate(zip(estimates, colours, strict=True)):
        a = associate(est, reference)
        e = fit_alignment(a.est, a.ref, "first").apply(a.est)
        err = np.degrees(geo.wrap_angle(e.se2[:, 2] - a.ref.se2[:, 2]))
        ax.plot(a.est.stamps - a.est.stamps[0], err, color=colour, label=est.name or f"estimate {k + 1}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("heading error [deg]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig
