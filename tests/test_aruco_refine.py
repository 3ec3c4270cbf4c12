"""lego_slam.aruco.refine: linearising only around the markers changes no corner; edge cases of the boxes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from helpers import aruco_scene

from lego_slam.aruco import MarkerDetector, get_dictionary, refine_corners_lines
from lego_slam.aruco import refine as refine_module

GAMMA = 2.2


def _scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """:func:`helpers.aruco_scene` at this file's gamma."""
    return aruco_scene(rng, GAMMA)


def _full_linear_image(gray, gamma, quads, pad):
    """The reference: every pixel linearised."""
    return cv2.LUT(gray, refine_module._linear_lut(gamma))


@pytest.mark.parametrize("limit", [0.4, 0.7])
def test_boxes_give_the_corners_of_the_fully_linearised_image(monkeypatch, limit):
    rng = np.random.default_rng(4)
    gray, quads = _scene(rng)
    got = refine_corners_lines(gray, quads, cells=6, gamma=GAMMA, limit=limit)
    monkeypatch.setattr(refine_module, "_linear_image", _full_linear_image)
    want = refine_corners_lines(gray, quads, cells=6, gamma=GAMMA, limit=limit)
    np.testing.assert_array_equal(got, want)
    assert np.abs(got - quads).max() > 0.1  # the refinement did move corners (not a trivial equality)


def test_linear_image_covers_every_pixel_a_profile_reads():
    rng = np.random.default_rng(5)
    gray = rng.integers(0, 256, (60, 80), dtype=np.uint8)
    full = cv2.LUT(gray, refine_module._linear_lut(GAMMA))
    # one quad inside, one across the left border, one wholly below the image
    quads = np.array(
        [
            [[20, 20], [40, 20], [40, 40], [20, 40]],
            [[-10, 5], [6, 5], [6, 20], [-10, 20]],
            [[30, 70], [50, 70], [50, 90], [30, 90]],
        ],
        float,
    )
    pad = np.array([1.0, 2.0, 3.0])
    img = refine_module._linear_image(gray, GAMMA, quads, pad)
    for q, p in zip(quads, pad):
        # every point within `pad` of the quad's box, read the way cv2.remap reads it (clamped to the image)
        x = np.linspace(q[:, 0].min() - p, q[:, 0].max() + p, 41)
        y = np.linspace(q[:, 1].min() - p, q[:, 1].max() + p, 41)
        X, Y = np.meshgrid(x, y)
        for dx in (0, 1):
            for dy in (0, 1):
                cols = np.clip(np.floor(X).astype(int) + dx, 0, gray.shape[1] - 1)
                rows = np.clip(np.floor(Y).astype(int) + dy, 0, gray.shape[0] - 1)
                np.testing.assert_array_equal(img[rows, cols], full[rows, cols])


def test_degenerate_input():
    gray = np.full((50, 50), 200, np.uint8)
    assert refine_corners_lines(gray, np.zeros((0, 4, 2))).shape == (0, 4, 2)
    bad = np.array([[[np.nan, 1.0], [20.0, 1.0], [20.0, 20.0], [1.0, 20.0]]])
    tiny = np.array([[[10.0, 10.0], [14.0, 10.0], [14.0, 14.0], [10.0, 14.0]]])  # sides under 8 px
    flat = np.array([[[10.0, 10.0], [40.0, 10.0], [40.0, 40.0], [10.0, 40.0]]])  # no edge in a flat image
    for quad in (bad, tiny, flat):
        np.testing.assert_array_equal(refine_corners_lines(gray, quad), quad.astype(np.float32))


def test_detector_reuses_its_opencv_detector_and_corners_are_float32():
    det = MarkerDetector("DICT_4X4_50")
    opencv = det.detector
    img = np.full((200, 200), 255, np.uint8)
    img[50:150, 50:150] = cv2.aruco.generateImageMarker(get_dictionary("DICT_4X4_50"), 7, 100)
    first = det.detect(img)
    second = det.detect(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    assert det.detector is opencv
    assert first.corners.dtype == np.float32 and first.rejected_corners.dtype == np.float32
    np.testing.assert_array_equal(first.corners, second.corners)
    empty = det.detect(np.full((100, 100), 255, np.uint8))
    assert len(empty) == 0 and empty.corners.shape == (0, 4, 2) and empty.rejected_corners.shape[1:] == (4, 2)
