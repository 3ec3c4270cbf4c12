"""Pictures of occupancy grids: one map, maps side by side with their scores, errors, a time slider.

Every function returns a :class:`matplotlib.figure.Figure` (or an ipywidgets
widget for :func:`map_slider`); none calls ``plt.show()``.  Maps are (H, W)
int8 in the −1 / 0 / 100 convention, drawn with ``origin="lower"`` in world
metres: unknown grey, free white, occupied black.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..grid.grid import GridSpec


def _figure(figsize):
    from matplotlib.figure import Figure  # matplotlib: slow to import

    return Figure(figsize=figsize, layout="constrained")


def _rgb(occupancy: np.ndarray) -> np.ndarray:
    occ = np.asarray(occupancy)
    img = np.full(occ.shape + (3,), 0.62)
    img[occ == 0] = 1.0
    img[occ == 100] = 0.0
    between = (occ > 0) & (occ < 100)
    img[between] = (1.0 - occ[between] / 100.0)[:, None]
    return img


def draw_occupancy(
    ax, occupancy: np.ndarray, spec: GridSpec, *, path: np.ndarray | None = None, title: str = ""
):
    """Draw one map into ``ax`` (x, y in metres); ``path`` (N, 2+) is drawn on top in orange."""
    ax.imshow(_rgb(occupancy), origin="lower", extent=spec.extent, interpolation="nearest")
    if path is not None:
        p = np.asarray(path)
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:orange", lw=1.2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize="medium")
    return ax


def _zoom(ax, box):
    if box is not None:
        ax.set_xlim(box[0], box[1])
        ax.set_ylim(box[2], box[3])


def plot_occupancy(
    occupancy: np.ndarray,
    spec: GridSpec,
    *,
    path: np.ndarray | None = None,
    title: str = "",
    box: tuple[float, float, float, float] | None = None,
    figsize=(6.0, 5.0),
):
    """One map as a figure; ``box = (xmin, xmax, ymin, ymax)`` zooms in (metres)."""
    fig = _figure(figsize)
    ax = fig.add_subplot(1, 1, 1)
    draw_occupancy(ax, occupancy, spec, path=path, title=title)
    _zoom(ax, box)
    return fig


def plot_maps(
    maps: Mapping[str, np.ndarray],
    spec: GridSpec,
    *,
    scores: Mapping[str, object] | None = None,
    paths: Mapping[str, np.ndarray] | None = None,
    box: tuple[float, float, float, float] | None = None,
    ncols: int | None = None,
    panel_size: float = 4.0,
):
    """Several maps of the same grid side by side, each titled with its score (if given)."""
    names = list(maps)
    ncols = ncols or len(names)
    nrows = int(np.ceil(len(names) / ncols))
    fig = _figure((panel_size * ncols, panel_size * nrows * 0.9))
    for k, name in enumerate(names):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        title = name
        s = (scores or {}).get(name)
        if s is not None:
            title += f"\nprecision {s.occupied_precision:.2f}  recall {s.occupied_recall:.2f}  free IoU {s.free_iou:.2f}"
        draw_occupancy(ax, maps[name], spec, path=(paths or {}).get(name), title=title)
        _zoom(ax, box)
    return fig


def plot_map_errors(
    estimate: np.ndarray,
    truth: np.ndarray,
    spec: GridSpec,
    *,
    tolerance_cells: float = 1.0,
    box: tuple[float, float, float, float] | None = None,
    title: str = "",
    figsize=(6.0, 5.0),
):
    """Where a map is right and wrong: walls found (green), spurious (red), missed (blue)."""
    from matplotlib.patches import Patch  # matplotlib: slow to import
    from scipy import ndimage  # scipy: slow to import

    est, tru = np.asarray(estimate), np.asarray(truth)
    e_occ, t_occ = est == 100, tru == 100
    near_t = ndimage.distance_transform_cdt(~t_occ, metric="chessboard") <= tolerance_cells
    near_e = ndimage.distance_transform_cdt(~e_occ, metric="chessboard") <= tolerance_cells
    img = _rgb(est) * 0.35 + 0.65
    img[e_occ & near_t] = (0.1, 0.6, 0.1)
    img[e_occ & ~near_t] = (0.85, 0.1, 0.1)
    img[t_occ & ~near_e] = (0.1, 0.3, 0.9)
    fig = _figure(figsize)
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(img, origin="lower", extent=spec.extent, interpolation="nearest")
    ax.legend(
        handles=[
            Patch(color=(0.1, 0.6, 0.1), label="wall found"),
            Patch(color=(0.85, 0.1, 0.1), label="spurious"),
            Patch(color=(0.1, 0.3, 0.9), label="missed"),
        ],
        loc="upper right",
        fontsize="small",
    )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize="medium")
    _zoom(ax, box)
    return fig


def plot_history(
    history: Sequence[tuple[float, np.ndarray]],
    spec: GridSpec,
    *,
    n_panels: int = 4,
    box: tuple[float, float, float, float] | None = None,
    panel_size: float = 3.2,
    start: float | None = None,
):
    """A few snapshots of a map being built (``MapResult.history``), left to right in time.

    Each panel is titled with the time of the last scan in it, counted from
    ``start`` (seconds; default the first snapshot's stamp — pass the first
    scan's stamp to count from the start of the recording).
    """
    if not history:
        raise ValueError("plot_history: empty history (build the map with history_every > 0)")
    idx = np.unique(np.linspace(0, len(history) - 1, n_panels).round().astype(int))
    fig = _figure((panel_size * len(idx), panel_size))
    t0 = history[0][0] if start is None else start
    for k, i in enumerate(idx):
        ax = fig.add_subplot(1, len(idx), k + 1)
        stamp, occ = history[i]
        draw_occupancy(ax, occ, spec, title=f"t = {stamp - t0:.1f} s")
        _zoom(ax, box)
    return fig


def _map_legend(ax, path_label: str | None) -> None:
    """Legend of the cell colours (and of the path, if drawn), outside the axes on the right."""
    from matplotlib.lines import Line2D  # matplotlib: slow to import
    from matplotlib.patches import Patch  # matplotlib: slow to import

    handles = [
        Patch(facecolor="white", edgecolor="0.3", label="free (p < 0.35)"),
        Patch(facecolor="0.62", edgecolor="0.3", label="unknown"),
        Patch(facecolor="black", edgecolor="0.3", label="occupied (p > 0.8)"),
    ]
    if path_label:
        handles.append(Line2D([], [], color="tab:orange", lw=1.5, label=path_label))
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        fontsize=9,
        title_fontsize=9,
        title="cells",
    )


def map_slider(
    history: Sequence[tuple[float, np.ndarray]],
    spec: GridSpec,
    *,
    path: tuple[np.ndarray, np.ndarray] | None = None,
    box: tuple[float, float, float, float] | None = None,
    start: float | None = None,
):
    """An interactive slider over time showing the map being built.

    The slider counts snapshots from 1, as the title does; the title gives
    the time of the last scan in the snapshot, counted from ``start``.  A
    legend explains the cell colours and the path.

    Parameters
    ----------
    history : list of (stamp, (H, W) int8)
        ``MapResult.history``.
    spec : GridSpec
    path : (stamps (N,), positions (N, 2)), optional
        The robot's path (seconds, metres), drawn up to the snapshot's time.
    box : (xmin, xmax, ymin, ymax), optional
    start : float, optional
        Time zero (seconds): default the path's first stamp, else the first snapshot's.

    Returns
    -------
    ipywidgets.Widget, or a matplotlib Figure
        Without ipywidgets :func:`plot_history`'s static snapshots are
        returned instead.  Headless (no front-end, as under ``nbval``) the
        widget is still built and draws its last snapshot once.  The widget's
        ``.children`` are the slider and the output area.
    """
    if start is None:
        start = float(np.asarray(path[0])[0]) if path is not None else None
    try:
        import ipywidgets as widgets  # notebooks only
        from IPython.display import display  # notebooks only
    except ImportError:
        return plot_history(history, spec, box=box, start=start)
    if not history:
        raise ValueError("map_slider: empty history (build the map with history_every > 0)")
    t0 = history[0][0] if start is None else start
    out = widgets.Output()

    def show(k: int) -> None:
        stamp, occ = history[k - 1]
        fig = _figure((7.8, 5.0))
        ax = fig.add_subplot(1, 1, 1)
        p = None
        if path is not None:
            keep = np.asarray(path[0]) <= stamp
            p = np.asarray(path[1])[keep]
        title = f"snapshot {k}/{len(history)}: the map at t = {stamp - t0:.1f} s"
        draw_occupancy(ax, occ, spec, path=p, title=title)
        _map_legend(ax, "robot path so far" if path is not None else None)
        _zoom(ax, box)
        out.clear_output(wait=True)
        with out:
            display(fig)

    slider = widgets.IntSlider(
        value=len(history),
        min=1,
        max=len(history),
        description="snapshot",
        continuous_update=False,
        layout=widgets.Layout(width="460px"),
    )
    slider.observe(lambda change: show(change["new"]), names="value")
    show(slider.value)
    return widgets.VBox([slider, out])
