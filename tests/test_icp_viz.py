"""lego_slam.viz.icp: the convergence animation, the GIF and the headless explorer."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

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


def test_plot_registration_draws_moved_source(case):
    src, dst, res = case
    fig = plot_registration(src, dst, res)
    moved = fig.axes[0].lines[2]
    np.testing.assert_allclose(np.column_stack(moved.get_data()), res.transform(src), atol=1e-9)
    assert "dx=1.000" in fig.axes[0].get_title()


def test_explorer_builds_headless_and_reacts():
    pytest.importorskip("ipywidgets")
    scans = [room_scan([0.05 * k, 0.0, 0.02 * k], n_beams=240) for k in range(4)]
    box = icp_explorer(scans)
    first = box.last_result
    assert first is not None and first.config.method == "p2l"
    np.testing.assert_allclose(first.pose, [0.05, 0.0, 0.02], atol=5e-3)
    box.children[1].value = "p2p"  # a control change recomputes
    box.children[2].value = "nn"
    assert box.last_result.config.method == "p2p" and box.last_result.config.correspondence == "nn"
    box.children[1].value = "p2l"
    box.children[0].value = 3
    assert box.last_result.config.method == "p2l"
    np.testing.assert_allclose(box.last_result.pose, [0.05, 0.0, 0.02], atol=5e-3)


def test_explorer_without_ipywidgets_is_one_static_figure(monkeypatch):
    import sys

    from matplotlib.figure import Figure

    monkeypatch.setitem(sys.modules, "ipywidgets", None)  # ``import ipywidgets`` raises ImportError
    scans = [room_scan([0.05 * k, 0.0, 0.02 * k], n_beams=240) for k in range(4)]
    fig = icp_explorer(scans, gap=2)
    assert isinstance(fig, Figure) and fig.canvas.manager is None  # not a pyplot figure: shown once
    res = fig.last_result
    assert res.config.method == "p2l" and res.config.correspondence == "unique"
    # the first pair with the default controls: scans[2] onto scans[0]
    np.testing.assert_allclose(res.pose, [0.1, 0.0, 0.04], atol=5e-3)
    moved = fig.axes[0].lines[2]
    np.testing.assert_allclose(np.column_stack(moved.get_data()), res.transform(scans[2]), atol=1e-9)
    with pytest.raises(ValueError, match="more than 2 scans"):
        icp_explorer(scans[:2], gap=2)
