"""ICP pictures: one registration, its convergence as an animation, and an interactive explorer.

* :func:`plot_registration` — source before/after, target, correspondences.
* :func:`animate_icp` — the report's figure 2: the source scan walking onto
  the target iteration by iteration, built from ``icp(..., history=True)``;
  :func:`save_gif` writes it with Pillow, :func:`animation_html` shows it
  inline in a notebook.
* :func:`icp_explorer` — an ipywidgets panel (target scan, scan gap,
  initial guess, metric, correspondence rule, rejection distance,
  iterations) drawing the source before (red) and after (green) ICP on the
  target (blue), with a readout of scan numbers, RMSE over inliers and
  inlier fraction; it works headless (builds the widget, draws once) and
  without ipywidgets returns one static figure instead.

Nothing here calls ``plt.show()``; matplotlib and ipywidgets are imported
inside the functions.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..core import geometry as geo
from ..core.atomic import atomic_path
from ..icp.config import ICPResult

__all__ = [
    "plot_registration",
    "animate_icp",
    "save_gif",
    "animation_html",
    "icp_explorer",
    "explorer_register",
]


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
    figsize: tuple[float, float] = (5, 5.6),
):
    """Animation of ICP convergence from ``result.history`` (report figure 2).

    Frame ``k`` shows the source moved by iteration ``k``'s estimate, the
    correspondences that iteration used and its RMSE; the last ``hold``
    frames show the final alignment. The text is sized for :func:`save_gif`'s
    default resolution: 10 pt or more, which is 14 px or more at 100 dpi.

    Parameters
    ----------
    source, target : (N, 2), (M, 2) float
        Points, metres.
    result : ICPResult
        From ``icp(source, target, ..., history=True)``.
    interval : int
        Milliseconds per frame.
    max_lines : int
        Correspondences drawn per frame, at most.
    hold : int
        Frames showing the final alignment.
    max_frames : int
        At most this many iteration frames (the first ones, then evenly
        spaced ones up to the last), to keep GIFs small.
    figsize : (float, float)
        Inches.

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
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    ax.plot(target[:, 0], target[:, 1], ".", ms=3, color="tab:blue", label="target (Sₙ₋₁)")
    (src_line,) = ax.plot([], [], ".", ms=3, color="tab:red", label="source (Sₙ), moved")
    ax.plot([], [], ".", ms=3, color="tab:green", label="source, final")
    lines = LineCollection([], colors="0.55", linewidths=0.6, label="pairs used")
    ax.add_collection(lines)
    text = ax.set_title("", loc="left", fontsize=10, family="monospace")
    allpts = np.vstack([target, source, result.transform(source)] + [_moved(s.T, source) for s in states])
    lo, hi = allpts.min(0), allpts.max(0)
    pad = 0.05 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]", fontsize=11)
    ax.set_ylabel("y [m]", fontsize=11)
    ax.tick_params(labelsize=10)
    fig.legend(loc="outside lower center", ncols=2, fontsize=10, markerscale=3, frameon=False)
    n = len(order)
    total = len(states)

    def draw(k: int):
        if k < n:
            st = states[order[k]]
            m = _moved(st.T, source)
            sel = np.linspace(0, len(st.src_idx) - 1, min(max_lines, len(st.src_idx))).astype(int)
            segs = np.stack([m[st.src_idx[sel]], target[st.dst_idx[sel]]], axis=1)
            lines.set_segments(segs)
            T, label = st.T, f"iteration {order[k] + 1}/{total}  RMSE {1e3 * st.rmse:.2f} mm"
            src_line.set_color("tab:red")
        else:
            lines.set_segments([])
            T, label = result.T, f"final ({total} iterations)  RMSE {1e3 * result.rmse:.2f} mm"
            m = result.transform(source)
            src_line.set_color("tab:green")
        src_line.set_data(m[:, 0], m[:, 1])
        yaw = np.degrees(np.arctan2(T[1, 0], T[0, 0]))
        text.set_text(f"{label}\ndx {T[0, 2]:+.3f} m  dy {T[1, 2]:+.3f} m  yaw {yaw:+.2f}°")
        return src_line, lines, text

    anim = FuncAnimation(fig, draw, frames=n + hold, interval=interval, blit=False)
    plt.close(fig)  # keep notebooks from drawing the empty first frame twice
    return anim


#: colours of :func:`animate_icp`'s frames (and their blends with white): one GIF palette for every frame
_GIF_COLOURS = ("black", "0.55", "0.8", "tab:blue", "tab:red", "tab:green")


def _gif_palette():
    """A ``P``-mode Pillow image whose palette holds :data:`_GIF_COLOURS` blended with white in 16 steps."""
    from matplotlib.colors import to_rgb  # matplotlib: slow to import
    from PIL import Image  # Pillow: imported with matplotlib

    white = np.ones(3)
    levels = np.linspace(0.0, 1.0, 16)
    rgb = [white]
    for colour in _GIF_COLOURS:
        c = np.asarray(to_rgb(colour))
        rgb.extend(white + a * (c - white) for a in levels[1:])
    table = np.round(255 * np.asarray(rgb)).astype(np.uint8).ravel().tolist()
    pal = Image.new("P", (1, 1))
    pal.putpalette(table + [255] * (768 - len(table)))
    return pal


def save_gif(anim, path: str | os.PathLike[str], *, fps: int = 3, dpi: int = 100) -> Path:
    """Write an animation as a GIF with Pillow, atomically; returns the path.

    Every frame is mapped onto one fixed palette (the colours of
    :func:`animate_icp` and their blends with white), so a colour that covers
    few pixels in one frame, such as a legend swatch, keeps its colour, and the
    file compresses well. ``dpi``: pixels per inch; at the default,
    :func:`animate_icp`'s 5-inch figure is 500 px wide and its 10 pt text 14 px high.
    """
    from matplotlib.animation import PillowWriter  # matplotlib: slow to import
    from PIL import Image  # Pillow: imported with matplotlib

    palette = _gif_palette()

    class _OnePaletteWriter(PillowWriter):
        def finish(self):
            frames = [
                f.convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE) for f in self._frames
            ]
            frames[0].save(
                self.outfile, save_all=True, append_images=frames[1:], duration=int(1000 / self.fps), loop=0
            )

    path = Path(path)
    with atomic_path(path) as tmp:
        anim.save(tmp.with_suffix(".gif"), writer=_OnePaletteWriter(fps=fps), dpi=dpi)
        if tmp.suffix != ".gif":
            tmp.with_suffix(".gif").rename(tmp)
    return path


def animation_html(anim) -> str:
    """HTML/JavaScript player of an animation for inline display (``IPython.display.HTML``)."""
    return anim.to_jshtml()


#: the explorer's choices: scan gaps, rejection distances (metres) and iteration caps
EXPLORER_GAPS = (1, 2, 5, 10, 20)
EXPLORER_DISTANCES = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
EXPLORER_ITERATIONS = (1, 2, 3, 5, 10, 20, 30, 50, 100)
#: the explorer's starting controls: initial guess [x (m), y (m), yaw (°)] and the ICP settings
EXPLORER_DEFAULTS = {
    "guess": (0.0, 0.0, 10.0),
    "method": "p2l",
    "correspondence": "unique",
    "max_distance": 0.3,
    "max_iterations": 30,
}
#: a registration counts as "found the pose" within this distance (metres) and angle (degrees) of the truth
FOUND_METRES, FOUND_DEGREES = 0.05, 2.0


def explorer_register(source: np.ndarray, target: np.ndarray, guess, config) -> ICPResult:
    """The explorer's default registration: :func:`lego_slam.icp.icp` of ``source`` onto ``target``.

    Parameters
    ----------
    source, target : (N, 2), (M, 2) float
        Points in beam order (metres), each in its own scan's frame.
    guess : (3,) float
        Initial pose of the source in the target frame ``[x (m), y (m), yaw (rad)]``.
    config : ICPConfig
    """
    from ..icp import ICPTarget, icp  # scipy: slow to import

    return icp(source, ICPTarget(target, ordered=True), np.asarray(guess, float), config)


def _round_step(n: int, positions: int = 50) -> int:
    """The smallest of 1, 2, 5, 10, 20, 25, 50, 100, … that splits ``n`` scans into at most ``positions`` steps."""
    for step in (1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000):
        if n / step <= positions:
            return step
    return int(np.ceil(n / positions))


def _guess_pose(x: float, y: float, yaw_deg: float) -> np.ndarray:
    return np.array([x, y, np.radians(yaw_deg)])


def _explorer_figure(source, target, guess, result, *, numbers, limits):
    """Target (blue), source at the initial guess (red) and after ICP (green), on a figure pyplot does not track."""
    from matplotlib.figure import Figure  # matplotlib: slow to import

    fig = Figure(figsize=(8.4, 5.4), dpi=100, layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    before = geo.transform_points(guess, source)
    ax.plot(*target.T, ".", ms=3, color="tab:blue", label=f"target: scan {numbers[0]}")
    ax.plot(*before.T, ".", ms=3, color="tab:red", alpha=0.6, label=f"scan {numbers[1]} at the initial guess")
    ax.plot(*result.transform(source).T, ".", ms=3, color="tab:green", label=f"scan {numbers[1]} after ICP")
    ax.plot([0], [0], "k+", ms=12, mew=2, label="target scan's robot")
    ax.set_xlim(limits[0], limits[1])
    ax.set_ylim(limits[2], limits[3])
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel(f"x [m], frame of scan {numbers[0]}", fontsize=10)
    ax.set_ylabel(f"y [m], frame of scan {numbers[0]}", fontsize=10)
    ax.set_title(f"scan {numbers[1]} registered onto scan {numbers[0]}", fontsize=11)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)  # outside: never over a wall
    return fig


def _readout(numbers, stamps, guess, result, truth) -> str:
    """The explorer's text under the controls, as HTML."""
    a, b = numbers
    apart = f" ({stamps[b] - stamps[a]:.1f} s apart)" if stamps is not None else ""
    status = "converged" if result.converged else "stopped at the iteration cap"
    lines = [
        f"<b>scan {a} → scan {b}</b>{apart}: scan {b} registered onto scan {a}",
        f"initial guess x {guess[0]:+.2f} m, y {guess[1]:+.2f} m, yaw {np.degrees(guess[2]):+.0f}° → "
        f"ICP: x {result.dx:+.3f} m, y {result.dy:+.3f} m, yaw {np.degrees(result.yaw):+.1f}° "
        f"after {result.iterations} iterations ({status})",
        f"<b>RMSE over inliers {1e3 * result.rmse:.1f} mm</b>, inliers {result.inlier_fraction:.0%} of the scan",
    ]
    if truth is not None:
        t = np.asarray(truth(a, b), float)
        dist = float(np.hypot(*(result.pose[:2] - t[:2])))
        ang = float(np.degrees(abs(geo.wrap_angle(result.pose[2] - t[2]))))
        found = dist <= FOUND_METRES and ang <= FOUND_DEGREES
        mark = "✔ found the pose" if found else "✘ missed the pose"
        lines.append(f"{mark}: off the true pose by {1e3 * dist:.0f} mm and {ang:.1f}°")
    return "<br>".join(lines)


def icp_explorer(
    scans: Sequence[np.ndarray],
    *,
    stamps: np.ndarray | None = None,
    truth: Callable | None = None,
    register: Callable | None = None,
    start: int = 0,
    gaps: Sequence[int] = EXPLORER_GAPS,
):
    """An ipywidgets panel to try ICP on a pair of scans: initial guess, gap, metric, matches, gate, iterations.

    Scan ``b = a + gap`` (the source) is registered onto scan ``a`` (the
    target), starting from the initial guess set by the sliders (a pose of
    the source in the target's frame).  The figure shows the target (blue),
    the source at the initial guess (red) and after ICP (green), at fixed
    axes so that only the scans move; the text under the controls gives the
    scan numbers, the guess, the result, the RMSE over the inliers with the
    inlier fraction beside it, and (with ``truth``) how far the result is
    from the true pose.  Headless (no front-end, as under ``nbval``) the
    widget is still built and drawn once.  Without ipywidgets the default
    controls' registration is returned as one static figure.

    Parameters
    ----------
    scans : sequence of (N, 2) float
        ``scans[k]`` holds the points of scan number ``k`` in beam order
        (metres, robot frame).
    stamps : (len(scans),) float, optional
        Scan times (seconds): the readout gives the time between the scans.
    truth : callable, optional
        ``truth(a, b) -> (3,)``, the true pose of scan ``b`` in scan ``a``'s
        frame ``[x (m), y (m), yaw (rad)]``: the readout says whether ICP found it.
    register : callable, optional
        ``register(source, target, guess, config) -> ICPResult``; default
        :func:`explorer_register`.
    start : int
        The target scan first shown (rounded down to a position of the scan slider).
    gaps : sequence of int
        The choices of the scan-gap slider (scans); it starts at the middle one.

    Returns
    -------
    ipywidgets.VBox, or a matplotlib Figure without ipywidgets
        Both carry ``.last_result`` (the :class:`ICPResult` drawn last).  The
        widget also has ``.controls`` (name → widget: ``target``, ``gap``,
        ``yaw``, ``x``, ``y``, ``method``, ``matches``, ``max_distance``,
        ``iterations``), ``.readout`` (an HTML widget), ``.last_pair``
        ``(a, b)``, and ``.update()`` (redraws; used by tests).  Figures are
        not registered with pyplot, so a notebook shows each once.
    """
    from ..icp import ICPConfig  # scipy: slow to import

    gaps = sorted(int(g) for g in gaps)
    n = len(scans)
    if not gaps or gaps[0] < 1 or n <= gaps[-1]:
        raise ValueError(
            f"icp_explorer needs more than {gaps[-1] if gaps else 0} scans and gaps ≥ 1, got {n} scans"
        )
    register = register or explorer_register
    d = EXPLORER_DEFAULTS
    step = _round_step(n - gaps[-1])
    targets = list(range(0, n - gaps[-1], step))
    first = max(t for t in targets if t <= max(start, 0))
    gap0 = gaps[len(gaps) // 2]

    def limits_of(a: int):
        pts = np.asarray(scans[a])
        lo, hi = pts.min(0) - 1.0, pts.max(0) + 1.0
        return lo[0], hi[0], lo[1], hi[1]

    def run(a, gap, guess, cfg):
        b = a + gap
        return (a, b), register(np.asarray(scans[b]), np.asarray(scans[a]), guess, cfg)

    def config_of(method, rule, dist, iters):
        return ICPConfig(method=method, correspondence=rule, max_distance=dist, max_iterations=iters)

    try:
        import ipywidgets as w  # notebooks only
    except ImportError:
        guess = _guess_pose(*d["guess"])
        cfg = config_of(d["method"], d["correspondence"], d["max_distance"], d["max_iterations"])
        pair, res = run(first, gap0, guess, cfg)
        fig = _explorer_figure(
            scans[pair[1]], scans[pair[0]], guess, res, numbers=pair, limits=limits_of(pair[0])
        )
        fig.last_result = res
        return fig
    from IPython.display import display  # notebooks only

    wide = {"layout": w.Layout(width="460px"), "style": {"description_width": "150px"}}
    quiet = {"continuous_update": False, **wide}
    c = {
        "target": w.SelectionSlider(options=targets, value=first, description="target scan", **quiet),
        "gap": w.SelectionSlider(options=gaps, value=gap0, description="scan gap [scans]", **quiet),
        "yaw": w.FloatSlider(
            value=d["guess"][2], min=-90, max=90, step=5, readout_format=".0f",
            description="initial rotation [°]", **quiet,
        ),
        "x": w.FloatSlider(
            value=d["guess"][0], min=-1, max=1, step=0.05, readout_format=".2f",
            description="initial x [m]", **quiet,
        ),
        "y": w.FloatSlider(
            value=d["guess"][1], min=-1, max=1, step=0.05, readout_format=".2f",
            description="initial y [m]", **quiet,
        ),
        "method": w.ToggleButtons(options=["p2p", "p2l"], value=d["method"], description="metric", style=wide["style"]),
        "matches": w.ToggleButtons(
            options=["nn", "unique", "mutual"], value=d["correspondence"], description="matches", style=wide["style"]
        ),
        "max_distance": w.SelectionSlider(
            options=[(f"{v:.2f} m", v) for v in EXPLORER_DISTANCES], value=d["max_distance"],
            description="max distance", **quiet,
        ),
        "iterations": w.SelectionSlider(
            options=EXPLORER_ITERATIONS, value=d["max_iterations"], description="max iterations", **quiet
        ),
    }  # fmt: skip
    readout = w.HTML()
    out = w.Output()
    box = w.VBox([*c.values(), readout, out])
    box.controls, box.readout, box.last_result, box.last_pair = c, readout, None, None

    def update(*_):
        guess = _guess_pose(c["x"].value, c["y"].value, c["yaw"].value)
        cfg = config_of(c["method"].value, c["matches"].value, c["max_distance"].value, c["iterations"].value)
        pair, res = run(c["target"].value, c["gap"].value, guess, cfg)
        box.last_result, box.last_pair = res, pair
        readout.value = _readout(pair, stamps, guess, res, truth)
        fig = _explorer_figure(
            scans[pair[1]], scans[pair[0]], guess, res, numbers=pair, limits=limits_of(pair[0])
        )
        out.clear_output(wait=True)
        with out:
            display(fig)

    for control in c.values():
        control.observe(update, names="value")
    box.update = update
    update()
    return box
