"""lego_slam.viz.icp: the convergence animation, the GIF and the headless explorer."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import re

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.icp import ICPConfig, icp
from lego_slam.icp.synthetic import room_scan
from lego_slam.viz.icp import animate_icp, animation_html, icp_explorer, plot_registration, save_gif


@pytest.fixture(scope="module")
def case():
    src = room_scan([0.0, 0.0, 0.0], n_beams=180)
    dst = geo.transform_points([1.0, 2.0, np.deg2rad(30.0)], src)
    res = icp(
        src, dst, config=ICPConfig(method="p2p", correspondence="nn", max_distance=np.inf), history=True
    )
    return src, dst, res


@pytest.mark.slow
def test_animation_frames_follow_the_history(case, tmp_path):
    from PIL import Image

    src, dst, res = case
    anim = animate_icp(src, dst, res, max_frames=8, hold=2)
    path = save_gif(anim, tmp_path / "icp.gif", fps=5, dpi=40)
    with Image.open(path) as im:
        # 8 iteration frames, then the final alignment (Pillow merges the identical hold frames)
        assert im.n_frames == min(8, res.iterations) + 1
    # the drawn source of the last frame is the final alignment
    line = anim._fig.axes[0].lines[1]
    np.testing.assert_allclose(np.column_stack(line.get_data()), res.transform(src), atol=1e-9)
    assert "<script" in animation_html(animate_icp(src, dst, res, max_frames=2, hold=1))
    with pytest.raises(ValueError, match="history=True"):
        animate_icp(src, dst, icp(src, dst, config=ICPConfig(method="p2p", max_distance=np.inf)))


@pytest.mark.slow
def test_gif_text_is_readable_and_one_palette_keeps_every_colour(case, tmp_path):
    from matplotlib.colors import to_rgb
    from PIL import Image

    src, dst, res = case
    anim = animate_icp(src, dst, res, max_frames=3, hold=1)
    fig = anim._fig
    texts = [t for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
    texts += [t for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels()]
    dpi = 100  # save_gif's default
    assert min(t.get_fontsize() for t in texts) * dpi / 72 >= 13.5  # at least 10 px for digits and capitals
    path = save_gif(anim, tmp_path / "icp.gif", fps=5)
    with Image.open(path) as im:
        assert im.size == (round(fig.get_figwidth() * dpi), round(fig.get_figheight() * dpi))
        im.seek(0)  # the first frame has no green points: only the legend's swatch is green
        colours = {c for _, c in im.convert("RGB").getcolors(maxcolors=1 << 16)}
    green = tuple(round(255 * v) for v in to_rgb("tab:green"))
    assert green in colours


def test_plot_registration_draws_moved_source(case):
    src, dst, res = case
    fig = plot_registration(src, dst, res)
    moved = fig.axes[0].lines[2]
    np.testing.assert_allclose(np.column_stack(moved.get_data()), res.transform(src), atol=1e-9)
    assert "dx=1.000" in fig.axes[0].get_title()


def test_explorer_builds_headless_and_reacts():
    pytest.importorskip("ipywidgets")
    scans = [room_scan([0.05 * k, 0.0, 0.02 * k], n_beams=240) for k in range(12)]
    truth = lambda a, b: geo.relative([0.05 * a, 0.0, 0.02 * a], [0.05 * b, 0.0, 0.02 * b])  # noqa: E731
    box = icp_explorer(scans, stamps=0.1 * np.arange(12), truth=truth, gaps=(1, 2, 5))
    c = box.controls
    assert box.last_pair == (0, 2) and box.last_result.config.method == "p2l"
    assert c["max_distance"].value == 0.3 and c["max_distance"].label == "0.30 m"
    assert c["yaw"].value == 10.0 and len(c["target"].options) <= 50
    np.testing.assert_allclose(box.last_result.pose, truth(0, 2), atol=5e-3)
    text = box.readout.value
    assert "scan 0 → scan 2" in text and "0.2 s apart" in text and "RMSE over inliers" in text
    assert re.search(r"inliers \d+% of the scan", text) and "✔ found the pose" in text
    c["method"].value = "p2p"  # a control change recomputes
    c["matches"].value = "nn"
    assert box.last_result.config.method == "p2p" and box.last_result.config.correspondence == "nn"
    c["gap"].value = 5
    c["target"].value = 5
    assert box.last_pair == (5, 10) and "scan 5 → scan 10" in box.readout.value
    c["yaw"].value = 90.0  # far from the truth: ICP settles elsewhere
    assert "✘ missed the pose" in box.readout.value
    figure = box.children[-1].outputs  # the output area holds the drawn figure
    assert figure is not None
    with pytest.raises(ValueError, match="more than 5 scans"):
        icp_explorer(scans[:5], gaps=(1, 5))


def test_explorer_figure_shows_before_and_after():
    from lego_slam.icp import ICPConfig as Config
    from lego_slam.viz.icp import _explorer_figure, explorer_register

    src = room_scan([0.1, 0.0, 0.05], n_beams=240)
    dst = room_scan([0.0, 0.0, 0.0], n_beams=240)
    guess = np.array([0.0, 0.0, np.radians(10.0)])
    res = explorer_register(src, dst, guess, Config())
    fig = _explorer_figure(src, dst, guess, res, numbers=(3, 8), limits=(-3, 3, -3, 3))
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:3] == ["target: scan 3", "scan 8 at the initial guess", "scan 8 after ICP"]
    colours = [line.get_color() for line in ax.lines[:3]]
    assert colours == ["tab:blue", "tab:red", "tab:green"]
    np.testing.assert_allclose(np.column_stack(ax.lines[1].get_data()), geo.transform_points(guess, src))
    np.testing.assert_allclose(np.column_stack(ax.lines[2].get_data()), res.transform(src))
    assert min(t.get_fontsize() for t in ax.get_legend().get_texts()) >= 8


def test_explorer_without_ipywidgets_is_one_static_figure(monkeypatch):
    import sys

    from matplotlib.figure import Figure

    monkeypatch.setitem(sys.modules, "ipywidgets", None)  # ``import ipywidgets`` raises ImportError
    scans = [room_scan([0.05 * k, 0.0, 0.02 * k], n_beams=240) for k in range(4)]
    fig = icp_explorer(scans, gaps=(2,))
    assert isinstance(fig, Figure) and fig.canvas.manager is None  # not a pyplot figure: shown once
    res = fig.last_result
    assert res.config.method == "p2l" and res.config.correspondence == "unique"
    # the first pair with the default controls: scans[2] onto scans[0], from a guess rotated by 10°
    np.testing.assert_allclose(res.pose, [0.1, 0.0, 0.04], atol=5e-3)
    moved = fig.axes[0].lines[2]
    np.testing.assert_allclose(np.column_stack(moved.get_data()), res.transform(scans[2]), atol=1e-9)
    with pytest.raises(ValueError, match="more than 2 scans"):
        icp_explorer(scans[:2], gaps=(2,))
