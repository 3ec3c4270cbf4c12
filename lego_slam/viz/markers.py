"""Pictures for the marker-SLAM chapters: marker maps seen from above, their errors, camera paths.

Every function returns a matplotlib ``Figure`` (never shows it).  Maps and
paths are drawn from above: x and y of their z-up frame, ``marker_map``
(:data:`lego_slam.marker_slam.MARKER_MAP_FRAME`).  An estimated map in its own
``marker_map`` (origin its first marker) is already a top view; to overlay it
on the true layout or the world's walls, pass it aligned
(``mm.transformed(map_error(mm, truth).T_true_est)``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .style import colours_of

#: colours of maps whose name is of no kind in :mod:`lego_slam.viz.style` (none of the kinds' own colours)
_OTHER = ("tab:red", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def _axes(ax, figsize=(6.4, 5.2)):
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
    return ax.figure, ax


def _colours(names, colours) -> list[str]:
    """One colour per name: ``colours`` if given, else the kind's (:func:`colours_of`), else one of ``_OTHER``."""
    if colours is not None:
        colours = list(colours)
        if len(colours) != len(names):
            raise ValueError(f"{len(names)} maps need {len(names)} colours, got {len(colours)}")
        return colours
    kinds = colours_of(names)
    others = iter(c for c in _OTHER if c not in kinds)
    return [c if c is not None else next(others, "0.4") for c in kinds]


def plot_marker_maps(
    maps: Mapping, world=None, *, ax=None, normals: float = 0.15, labels: bool = False, colours=None
):
    """Top view (x, y) of marker maps: a dot per marker centre and a tick along its normal.

    Parameters
    ----------
    maps : mapping name → MarkerMap (z up; in one frame, e.g. all aligned onto the truth)
    world : World, optional — walls and obstacles drawn in grey
    normals : float, metres — length of the normal ticks (0: none)
    labels : bool — write the ids of the first map
    colours : sequence of matplotlib colours, optional — one per map (default: the kind of each name,
        :mod:`lego_slam.viz.style`: the truth black, …)
    """
    fig, ax = _axes(ax)
    colours = _colours(list(maps), colours)
    if world is not None:
        for wall in world.walls:
            ax.plot(wall[:, 0], wall[:, 1], color="0.6", lw=2, zorder=0)
        for ob in world.obstacles:
            p = np.vstack([ob, ob[:1]])
            ax.plot(p[:, 0], p[:, 1], color="0.75", lw=1, zorder=0)
    for k, (name, mm) in enumerate(maps.items()):
        c = mm.centres
        (line,) = ax.plot(
            c[:, 0], c[:, 1], "o", ms=4, color=colours[k], label=f"{name} ({len(mm)} markers)", zorder=2 + k
        )
        if normals > 0:
            tip = c + normals * mm.T[:, :3, 2]
            seg = np.stack([c[:, :2], tip[:, :2]], 1)
            for s in seg:
                ax.plot(s[:, 0], s[:, 1], color=line.get_color(), lw=1, zorder=2 + k)
        if labels and k == 0:
            for i, p in zip(mm.ids, c):
                ax.annotate(str(int(i)), p[:2], fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8)
    return fig


def plot_marker_map_errors(errors: Mapping, *, ax=None, rotation: bool = False, colours=None):
    """Per-marker error of several maps (bars per marker id, log scale), the legend above the axes.

    Parameters
    ----------
    errors : mapping name → :class:`~lego_slam.marker_slam.MapAccuracy`
    rotation : bool — plot the orientation error (degrees) instead of the position error (metres)
    colours : sequence of matplotlib colours, optional — one per map (default: the kind of each name)
    """
    fig, ax = _axes(ax, (8.0, 3.8))
    n = len(errors)
    colours = _colours(list(errors), colours)
    for k, (name, e) in enumerate(errors.items()):
        v = e.rotation if rotation else e.position
        rms = e.rotation_rmse if rotation else e.position_rmse
        unit = "°" if rotation else " m"
        ax.bar(
            e.ids + (k - (n - 1) / 2) * 0.8 / n,
            v,
            width=0.8 / n,
            color=colours[k],
            label=f"{name}: RMS {rms:.3g}{unit}",
        )
    ax.set_yscale("log")
    ax.set_xlabel("marker id")
    ax.set_ylabel("orientation error [°]" if rotation else "position error [m]")
    # above the axes, where it cannot hide a bar
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=n, frameon=False)
    return fig


def plot_camera_paths(trajectories: Mapping, *, world=None, ax=None, every: int = 1):
    """Top view of trajectories (name → Trajectory, z up, all in one frame), with heading ticks."""
    fig, ax = _axes(ax)
    if world is not None:
        for wall in world.walls:
            ax.plot(wall[:, 0], wall[:, 1], color="0.6", lw=2, zorder=0)
    for name, tr in trajectories.items():
        p = tr.positions[::every]
        (line,) = ax.plot(p[:, 0], p[:, 1], ".-", ms=2, lw=0.8, label=name)
        R = tr.matrices[::every, :3, :3]
        fwd = R[:, :, 2] if "camera" in (tr.child_frame_id or "") else R[:, :, 0]
        for a, b in zip(p[::10], (p + 0.1 * fwd)[::10]):
            ax.plot([a[0], b[0]], [a[1], b[1]], color=line.get_color(), lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    return fig


def plot_markers_per_frame(counts: Mapping, *, ax=None):
    """Histogram of markers visible per frame for several capture strategies (name → (F,) int)."""
    fig, ax = _axes(ax, (6.4, 3.4))
    top = max(int(np.max(c)) for c in counts.values()) + 1
    bins = np.arange(top + 1) - 0.5
    for name, c in counts.items():
        ax.hist(c, bins=bins, histtype="step", lw=1.5, density=True, label=f"{name} (mean {np.mean(c):.1f})")
    ax.set_xlabel("markers in the frame")
    ax.set_ylabel("fraction of frames")
    ax.legend(fontsize=8)
    return fig
