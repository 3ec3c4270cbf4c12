"""``lego-slam figures``: stable file names, real images, an index; the committed docs/figures.

The whole set takes about a minute (``lego-slam figures --out docs/figures``); the tests build
three cheap figures and check the committed ones.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lego_slam.report.figures import FIGURES, make_figures

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow

DOCS = Path(__file__).resolve().parents[1] / "docs" / "figures"
SOME = ["fig02_icp_convergence", "fig05_aruco_detection", "fig06_marker_positions"]


def _assert_real_image(path: Path) -> None:
    with Image.open(path) as im:
        frames = getattr(im, "n_frames", 1)
        im.seek(0)
        a = np.asarray(im.convert("L"), dtype=float)
    assert min(a.shape) >= 200  # not a thumbnail
    assert a.std() > 15  # not blank
    assert len(np.unique(a)) > 20  # drawn content, not a flat colour or two
    if path.suffix == ".gif":
        assert frames >= 10  # an animation of the iterations


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    return out, make_figures(out, only=SOME)


def test_figures_written_with_stable_names(built):
    out, paths = built
    assert [p.name for p in paths] == [f"{s}.{'gif' if 'icp' in s else 'png'}" for s in SOME] + ["figures.md"]
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths)  # no temporary left over
    for p in paths[:-1]:
        _assert_real_image(p)
    index = (out / "figures.md").read_text()
    for p in paths[:-1]:
        assert f"]({p.name})" in index
    assert "33 iterations, final error" in index  # the numbers behind the GIF: ICP converged
    assert "position RMSE" in index


def test_gif_frames_differ(built):
    with Image.open(built[0] / "fig02_icp_convergence.gif") as im:
        im.seek(0)
        first = np.asarray(im.convert("L"), dtype=float)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("L"), dtype=float)
    assert np.abs(first - last).mean() > 1.0  # the source scan moves onto the target


def test_unknown_figure_is_refused(tmp_path):
    with pytest.raises(ValueError, match="fig02_icp_convergence"):
        make_figures(tmp_path, only=["fig99"])
    p = subprocess.run(
        [sys.executable, "-m", "lego_slam", "figures", "--out", str(tmp_path / "o"), "--only", "fig99"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "fig99" in p.stderr
    assert not (tmp_path / "o" / "figures.md").exists()


def test_committed_docs_figures():
    """docs/figures holds every figure (regenerated with the command), small enough for the README."""
    names = [f.filename for f in FIGURES]
    assert len(set(names)) == len(names)
    sizes = {n: (DOCS / n).stat().st_size for n in names}
    assert max(sizes.values()) <= 400_000 and sum(sizes.values()) <= 3_000_000
    index = (DOCS / "figures.md").read_text()
    for n in names:
        _assert_real_image(DOCS / n)
        assert f"]({n})" in index
