"""TUM round trip, interpolation and the trajectory checks."""

import numpy as np
import pytest

from lego_slam import TrajectoryError
from lego_slam.core.trajectory import Trajectory, read_tum, write_tum


def _circle(n=100):
    t = np.linspace(0, 10, n)
    poses = np.column_stack([np.cos(t), np.sin(t), t + np.pi / 2])
    return Trajectory.from_se2(t, poses, name="circle")


def test_tum_roundtrip(tmp_path):
    tr = _circle()
    write_tum(tmp_path / "c.tum", tr)
    back = read_tum(tmp_path / "c.tum")
    assert np.allclose(back.stamps, tr.stamps, atol=1e-9)
    assert np.allclose(back.positions, tr.positions, atol=1e-9)
    assert np.allclose(back.se2, tr.se2, atol=1e-9)


def test_interpolation_on_circle():
    tr = _circle(2000)
    mid = tr.interpolate(np.array([2.5]))
    assert np.allclose(mid.positions[0, :2], [np.cos(2.5), np.sin(2.5)], atol=1e-5)
    with pytest.raises(TrajectoryError, match="leave its span"):
        tr.interpolate(np.array([11.0]))


@pytest.mark.parametrize(
    "text, match",
    [
        ("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", "at least 3"),
        ("0 0 0 0 0 0 0 1\n2 nan 0 0 0 0 0 1\n3 0 0 0 0 0 0 1\n", "NaN"),
        ("0 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", "not strictly increasing"),
        ("0 0 0 0 0 0 1\n", "expected 8 fields"),
    ],
)
def test_bad_tum_files_name_the_file(tmp_path, text, match):
    f = tmp_path / "bad.tum"
    f.write_text(text)
    with pytest.raises(TrajectoryError, match=match) as err:
        read_tum(f)
    assert "bad.tum" in str(err.value)
