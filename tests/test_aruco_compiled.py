"""lego_slam.aruco.compiled: the compiled pass of the edge-line fit gives the numpy pass's corners."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from helpers import aruco_scene

from lego_slam.aruco import MarkerDetector, compiled, get_dictionary, refine_corners_lines
from lego_slam.aruco import refine as refine_module
from lego_slam.core import data
from lego_slam.io import open_recording

GAMMA = 2.2
# float32 corners: the two passes differ by rounding at most (libm's atan2, cos, sin; the centroid's sums)
ATOL = 1e-4

needs_numba = pytest.mark.skipif(compiled.numba is None, reason="numba not installed: refine uses numpy only")


def _scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """:func:`helpers.aruco_scene` at this file's gamma with one inverted marker."""
    return aruco_scene(rng, GAMMA, inverted=True)


def _numpy_pass(monkeypatch):
    monkeypatch.setattr(refine_module, "_pass_function", lambda: refine_module._corners)


@needs_numba
@pytest.mark.parametrize("seed", [4, 9])
@pytest.mark.parametrize("limit", [0.4, 0.7])
def test_compiled_pass_gives_the_numpy_corners(monkeypatch, seed, limit):
    rng = np.random.default_rng(seed)
    gray, quads = _scene(rng)
    assert refine_module._pass_function() is refine_module._corners_compiled
    got = refine_corners_lines(gray, quads, cells=6, gamma=GAMMA, limit=limit)
    _numpy_pass(monkeypatch)
    want = refine_corners_lines(gray, quads, cells=6, gamma=GAMMA, limit=limit)
    np.testing.assert_allclose(got, want, rtol=0, atol=ATOL)
    assert np.abs(got - quads).max() > 0.1  # the refinement did move corners (not a trivial equality)


@needs_numba
def test_compiled_pass_refuses_what_the_numpy_pass_refuses(monkeypatch):
    """A flat image has no edge: both keep the input corners; a marker half off its edges likewise."""
    rng = np.random.default_rng(2)
    gray, quads = _scene(rng)
    flat = np.full_like(gray, 200)
    far = quads + np.array([25.0, 0.0], np.float32)  # starting corners a third of the marker off
    got = [refine_corners_lines(g, q, cells=6, gamma=GAMMA) for g, q in ((flat, quads), (gray, far))]
    _numpy_pass(monkeypatch)
    want = [refine_corners_lines(g, q, cells=6, gamma=GAMMA) for g, q in ((flat, quads), (gray, far))]
    np.testing.assert_array_equal(got[0], quads)
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, rtol=0, atol=ATOL)
        np.testing.assert_array_equal(a == quads, b == quads)  # the same markers refused


@needs_numba
def test_uncompiled_loops_give_the_compiled_lines():
    """The plain-Python loops (what runs without numba's compiler) compute what the compiled ones do."""
    rng = np.random.default_rng(6)
    gray, quads = _scene(rng)
    img = cv2.LUT(gray, refine_module._linear_lut(GAMMA))
    xy = quads.astype(np.float64)
    cells = 6
    sides = np.linalg.norm(np.roll(xy, -1, axis=1) - xy, axis=2)
    reach = np.clip(0.3 * 0.5 * (np.roll(sides, 1, axis=1) + np.roll(sides, -1, axis=1)) / cells, 0.75, 3.0)
    args = (refine_module._T, refine_module._U)
    maps = compiled.profile_maps(xy, reach, *args)
    np.testing.assert_array_equal(compiled.profile_maps.py_func(xy, reach, *args), maps)
    prof = cv2.remap(img, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    prof = prof.reshape(refine_module.TAPS, refine_module.SAMPLES, -1)
    rest = (xy, reach, refine_module._T, refine_module._UMID, refine_module._EDGE_CONFIG)
    lines, valid = compiled.edge_lines(prof, *rest)
    py_lines, py_valid = compiled.edge_lines.py_func(prof, *rest)
    np.testing.assert_allclose(py_lines, lines, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(py_valid, valid)
    corners, ok = compiled.intersect(lines, valid)
    py_corners, py_ok = compiled.intersect.py_func(lines, valid)
    np.testing.assert_allclose(py_corners, corners, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(py_ok, ok)
    assert ok.all() and np.abs(corners - xy).max() > 0.1


def test_without_numba_the_numpy_pass_runs(monkeypatch):
    monkeypatch.setattr(compiled, "numba", None)
    assert refine_module._pass_function() is refine_module._corners
    img = np.full((200, 200), 255, np.uint8)
    img[50:150, 50:150] = cv2.aruco.generateImageMarker(get_dictionary("DICT_4X4_50"), 7, 100)
    found = MarkerDetector("DICT_4X4_50").detect(img)
    np.testing.assert_allclose(
        found.corners[0], [[49.5, 49.5], [149.5, 49.5], [149.5, 149.5], [49.5, 149.5]], atol=0.05
    )


@needs_numba
def test_compiled_pass_on_room_spin_frames(monkeypatch):
    """Real JPEG frames of the simulator (noise, blur, outlying edge points): the numpy pass's corners."""
    rec = open_recording(data.path("bags/room_spin"))
    try:
        frames = [f for _, f in rec.image().frames(range(0, len(rec.image()), 24))]
    finally:
        rec.close()
    det = MarkerDetector("DICT_4X4_100")
    got = [det.detect(f) for f in frames]
    _numpy_pass(monkeypatch)
    want = [det.detect(f) for f in frames]
    assert sum(len(d) for d in got) >= len(frames)  # markers were seen
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_allclose(a.corners, b.corners, rtol=0, atol=ATOL)
