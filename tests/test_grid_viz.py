"""lego_slam.viz.grid: figures of maps (colours, axes in metres) and the time slider."""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.grid import GridSpec
from lego_slam.viz.grid import map_slider, plot_history, plot_map_errors, plot_maps, plot_occupancy

SPEC = GridSpec(4, 3, 0.5, (1.0, -1.0, 0.0))
OCC = np.array([[-1, 0, 100, 50], [0, 0, 0, 0], [100, 100, -1, -1]], dtype=np.int8)


def test_plot_occupancy_colours_and_extent():
    fig = plot_occupancy(OCC, SPEC, path=np.array([[1.2, -0.8], [2.5, 0.2]]), title="t")
    ax = fig.axes[0]
    img = ax.images[0]
    assert img.get_extent() == [1.0, 3.0, -1.0, 0.5]
    rgb = np.asarray(img.get_array())
    np.testing.assert_allclose(rgb[0, 1], 1.0)  # free: white
    np.testing.assert_allclose(rgb[0, 2], 0.0)  # occupied: black
    np.testing.assert_allclose(rgb[0, 0], 0.62)  # unknown: grey
    np.testing.assert_allclose(rgb[0, 3], 0.5)  # 50 %: mid grey
    assert len(ax.lines) == 1 and ax.get_title() == "t"


def test_plot_maps_errors_and_history():
    from lego_slam.grid import score_map

    truth = np.zeros((3, 4), np.int8)
    truth[2] = 100
    fig = plot_maps({"a": OCC, "b": truth}, SPEC, scores={"a": score_map(OCC, truth)}, ncols=2)
    assert len(fig.axes) == 2 and "precision" in fig.axes[0].get_title() and fig.axes[1].get_title() == "b"
    fig = plot_map_errors(OCC, truth, SPEC)
    rgb = np.asarray(fig.axes[0].images[0].get_array())
    np.testing.assert_allclose(rgb[2, 0], (0.1, 0.6, 0.1))  # wall found
    np.testing.assert_allclose(rgb[2, 3], (0.1, 0.3, 0.9))  # missed (the nearest mapped wall is 2 cells away)
    hist = [(10.0 + k, OCC) for k in range(7)]
    fig = plot_history(hist, SPEC, n_panels=3)
    assert [a.get_title() for a in fig.axes] == ["t = 0.0 s", "t = 3.0 s", "t = 6.0 s"]
    with pytest.raises(ValueError, match="empty history"):
        plot_history([], SPEC)


def test_map_slider_widget():
    pytest.importorskip("ipywidgets")
    hist = [(10.0 + k, OCC) for k in range(5)]
    w = map_slider(hist, SPEC, path=(np.array([10.0, 12.0]), np.array([[1.2, -0.8], [2.5, 0.2]])))
    slider, out = w.children
    assert (slider.min, slider.max, slider.value) == (1, 5, 5)  # counts snapshots from 1, as the title does
    slider.value = 1  # redraws without error
    assert slider.value == 1


def test_map_slider_titles_time_and_legend(monkeypatch):
    pytest.importorskip("ipywidgets")
    import lego_slam.viz.grid as grid_viz

    drawn = []
    monkeypatch.setattr("IPython.display.display", lambda fig: drawn.append(fig))
    hist = [(10.0 + k, OCC) for k in range(5)]
    w = grid_viz.map_slider(hist, SPEC, path=(np.array([9.0, 12.0]), np.array([[1.2, -0.8], [2.5, 0.2]])))
    ax = drawn[-1].axes[0]
    assert ax.get_title() == "snapshot 5/5: the map at t = 5.0 s"  # from the path's first stamp
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["free (p < 0.35)", "unknown", "occupied (p > 0.8)", "robot path so far"]
    w.children[0].value = 1
    assert drawn[-1].axes[0].get_title() == "snapshot 1/5: the map at t = 1.0 s"


def test_map_slider_without_ipywidgets_is_the_static_history(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ipywidgets", None)  # ``import ipywidgets`` raises ImportError
    hist = [(10.0 + k, OCC) for k in range(5)]
    fig = map_slider(hist, SPEC)
    assert [a.get_title() for a in fig.axes] == ["t = 0.0 s", "t = 1.0 s", "t = 3.0 s", "t = 4.0 s"]
    fig = map_slider(hist, SPEC, start=8.0)  # time counted from the start of the recording
    assert fig.axes[0].get_title() == "t = 2.0 s"
