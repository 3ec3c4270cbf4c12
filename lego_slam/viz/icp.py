"""ICP pictures: one registration, its convergence as an animation, and an interactive explorer.

* :func:`plot_registration` — source before/after, target, correspondences.
* :func:`animate_icp` — the report's figure 2: the source scan walking onto
  the target iteration by iteration, built from ``icp(..., history=True)``;
  :func:`save_gif` writes it with Pillow, :func:`animation_html` shows it
  inline in a notebook.
* :func:`icp_explorer` — an ipywidgets panel (scan index, method,
  correspondence rule, rejection distance, iterations) that works headless:
  it builds and returns the widget, drawing once even without a front-end;
  without ipywidgets it returns one static registration figure instead.

Nothing here calls ``plt.show()``; matplotlib and ipywidgets are imported
inside the functions.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..core.atomic import atomic_path
from ..icp.config import ICPResult

__all__ = ["plot_registration", "animate_icp", "save_gif", "animation_html", "icp_explorer"]


def _moved(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ T[:2, :2].T + T[:2, 2]


def plot_registration(
    source: np.ndarray,
    target: np.ndarray,
    result: ICPResult | None = None,
    *,
    ax=None,
    title: str | None = None,
    show_correspondences: bool = True,
    max_lines: int = 150,
):
    """Target, source before and (with ``result``) after registration.

    Parameters
    ----------
    source, target : (N, 2), (M, 2) float
        Points (metres); ``source`` in its own frame, ``target`` in the target frame.
    result : ICPResult, optional
        Draws the moved source and, when the result has a history, the last
        iteration's correspondences.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6))
    else:
        fig = ax.figure
    ax.plot(target[:, 0], target[:, 1], ".", ms=3, color="tab:blue", label="target (Sₙ₋₁)")
    ax.plot(source[:, 0], source[:, 1], ".", ms=3, color="tab:red", alpha=0.35, label="source (Sₙ) before")
    if result is not None:
        moved = result.transform(source)
        ax.plot(moved[:, 0], moved[:, 1], ".", ms=3, color="tab:green", label="source after ICP")
        if show_correspondences and result.history:
            st = result.history[-1]
            m = _moved(st.T, source)
            sel = np.linspace(0, len(st.src_idx) - 1, min(max_lines, len(st.src_idx))).astype(int)
            for i, j in zip(st.src_idx[sel], st.dst_idx[sel]):
                ax.plot([m[i, 0], target[j, 0]], [m[i, 1], target[j, 1]], "-", lw=0.4, color="0.5")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title is None and result is not None:
        title = (
            f"dx={result.dx:.3f} m  dy={result.dy:.3f} m  yaw={np.degrees(result.yaw):.2f}°  "
            f"({result.iterations} it, RMSE {1e3 * result.rmse:.1f} mm)"
        )
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def animate_icp(
    source: np.ndarray,
    target: np.ndarray,
    result: ICPResult,
    *,
    interval: int = 400,
    max_lines: int = 120,
    hold: int = 3,
    max_frames: int = 25,
    figsize: tuple[float, float] = (6, 6),
):
    """Animation of ICP convergence from ``result.history`` (report figure 2).

    Frame ``k`` shows the source moved by iteration ``k``'s estimate, the
    correspondences that iteration used and its RMSE; the last ``hold``
    frames show the final alignment.

    Parameters
    ----------
    source, target : (N, 2), (M, 2) float
    result : ICPResult
        From ``icp(source, target, ..., history=True)``.
    interval : int
        Milliseconds per frame.
    max_frames : int
        At most this many iteration frames (the first ones, then evenly
        spaced ones up to the last), to keep GIFs small.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Its figure is ``anim._fig``; save with :func:`save_gif`.
    """
    import matplotlib.pyplot as plt  # matplotlib: slow to import
    from matplotlib.animation import FuncAnimation  # matplotlib: slow to import
    from matplotlib.collections import LineCollection  # matplotlib: slow to import

    if not result.history:
        raise ValueError("animate_icp needs a result computed with icp(..., history=True)")
    states = result.history
    order = np.arange(len(states))
    if len(states) > max_frames:
        head = max_frames // 2
        order = np.unique(
            np.concatenate([order[:head], np.linspace(head, len(states) - 1, max_frames - head)])
        )
        order = order.astype(int)
    fig, ax = plt.subplots(figsize=figsize)
    ax.plot(target[:, 0], target[:, 1], ".", ms=3, color="tab:blue", label="target (Sₙ₋₁)")
    (src_line,) = ax.plot([], [], ".", ms=2, color="tab:red", label="source (Sₙ)")
    lines = LineCollection([], colors="0.55", linewidths=0.5)
    ax.add_collection(lines)
    text = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9, family="monospace")
    allpts = np.vstack([target, source, result.transform(source)] + [_moved(s.T, source) for s in states])
    lo, hi = allpts.min(0), allpts.max(0)
    pad = 0.05 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="lower right", fontsize=8)
    n = len(order)
    total = len(states)

    def draw(k: int):
        if k < n:
            st = states[order[k]]
            m = _moved(st.T, source)
            sel = np.linspace(0, len(st.src_idx) - 1, min(max_lines, len(st.src_idx))).astype(int)
            segs = np.stack([m[st.src_idx[sel]], target[st.dst_idx[sel]]], axis=1)
            lines.set_segments(segs)
            T, label = st.T, f"iteration {order[k] + 1}/{total}  RMSE {1e3 * st.rmse:7.2f} mm"
            src_line.set_color("tab:red")
        else:
            lines.set_segments([])
            T, label = result.T, f"final ({total} it)  RMSE {1e3 * result.rmse:7.2f} mm"
            m = result.transform(source)
            src_line.set_color("tab:green")
        src_line.set_data(m[:, 0], m[:, 1])
        yaw = np.degrees(np.arctan2(T[1, 0], T[0, 0]))
        text.set_text(f"{label}\ndx {T[0, 2]:+.4f} m  dy {T[1, 2]:+.4f} m  yaw {yaw:+.3f}°")
        return src_line, lines, text

    anim = FuncAnimation(fig, draw, frames=n + hold, interval=interval, blit=False)
    plt.close(fig)  # keep notebooks from drawing the empty first frame twice
    return anim


def save_gif(anim, path: str | os.PathLike[str], *, fps: int = 3, dpi: int = 60) -> Path:
    """Write an animation as a GIF with Pillow, atomically; returns the path."""
    from matplotlib.animation import PillowWriter  # matplotlib: slow to import

    path = Path(path)
    with atomic_path(path) as tmp:
        anim.save(tmp.with_suffix(".gif"), writer=PillowWriter(fps=fps), dpi=dpi)
        if tmp.suffix != ".gif":
            tmp.with_suffix(".gif").rename(tmp)
    return path


def animation_html(anim) -> str:
    """HTML/JavaScript player of an animation for inline display (``IPython.display.HTML``)."""
    return anim.to_jshtml()


def icp_explorer(
    scans: Sequence[np.ndarray],
    *,
    register: Callable | None = None,
    gap: int = 1,
):
    """An ipywidgets panel to try ICP choices on consecutive scan pairs.

    Controls: scan index (source = ``scans[i]``, target = ``scans[i − gap]``),
    method (``p2p``/``p2l``), correspondence rule (``nn``/``unique``/``mutual``),
    rejection distance and iteration cap.  Headless (no front-end, as under
    ``nbval``) the widget is still built and drawn once.  Without ipywidgets
    installed it degrades like :func:`lego_slam.viz.grid.map_slider`: the
    registration of the first pair with the default controls is returned as
    a static figure.

    Parameters
    ----------
    scans : sequence of (N, 2) float
        Scan points in beam order (metres).  Keep the spacing between
        consecutive entries constant: every pair is ``gap`` entries apart.
    register : callable, optional
        ``register(source, target, config) -> ICPResult``; default
        :func:`lego_slam.icp.icp` with history.
    gap : int
        How many entries of ``scans`` the target lies before the source.

    Returns
    -------
    ipywidgets.VBox, or a matplotlib Figure without ipywidgets
        Both carry ``.last_result`` (the :class:`ICPResult` drawn last).  The
        widget's ``.children[-1]`` is the output area and ``.update()``
        redraws (used by tests).  The figure is not registered with pyplot,
        so a notebook shows it once, as a cell's value or with ``display``.
    """
    from ..icp import ICPConfig, ICPTarget, icp  # scipy: slow to import

    if len(scans) <= gap:
        raise ValueError(f"icp_explorer needs more than {gap} scans, got {len(scans)}")

    def default_register(src, dst, cfg):
        return icp(src, ICPTarget(dst, ordered=True), None, cfg, history=True)

    register = register or default_register
    defaults = {"method": "p2l", "correspondence": "unique", "max_distance": 0.3, "max_iterations": 30}
    try:
        import ipywidgets as w  # notebooks only
    except ImportError:
        return _static_registration(
            scans[gap], scans[0], register(scans[gap], scans[0], ICPConfig(**defaults))
        )
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    index = w.IntSlider(value=gap, min=gap, max=len(scans) - 1, description="scan")
    method = w.ToggleButtons(options=["p2p", "p2l"], value=defaults["method"], description="method")
    rule = w.ToggleButtons(
        options=["nn", "unique", "mutual"], value=defaults["correspondence"], description="matches"
    )
    dist = w.FloatLogSlider(
        value=defaults["max_distance"], base=10, min=-2, max=0.5, step=0.05, description="max dist"
    )
    iters = w.IntSlider(value=defaults["max_iterations"], min=1, max=100, description="iterations")
    out = w.Output()
    box = w.VBox([index, method, rule, dist, iters, out])
    box.last_result = None

    def update(*_):
        cfg = ICPConfig(
            method=method.value,
            correspondence=rule.value,
            max_distance=dist.value,
            max_iterations=iters.value,
        )
        src, dst = scans[index.value], scans[index.value - gap]
        res = register(src, dst, cfg)
        box.last_result = res
        out.clear_output(wait=True)
        with out:
            fig = plot_registration(src, dst, res)
            try:
                from IPython.display import display  # notebooks only

                display(fig)
            except ImportError:  # pragma: no cover
                pass
            plt.close(fig)

    for c in (index, method, rule, dist, iters):
        c.observe(update, names="value")
    box.update = update
    update()
    return box


def _static_registration(source: np.ndarray, target: np.ndarray, result: ICPResult):
    """:func:`plot_registration` on a figure pyplot does not track, carrying ``.last_result``."""
    from matplotlib.figure import Figure  # matplotlib: slow to import

    fig = Figure(figsize=(6, 6), layout="constrained")
    plot_registration(source, target, result, ax=fig.add_subplot(1, 1, 1))
    fig.last_result = result
    return fig
