"""decode_image: every raw encoding the kit reads, row padding, byte order, and the errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lego_slam.io.convert import decode_image


def _raw(img, encoding, *, pad=0, big=False):
    img = np.ascontiguousarray(img)
    h, w = img.shape[:2]
    if big:
        img = img.astype(img.dtype.newbyteorder(">"))
    rows = img.reshape(h, -1).view(np.uint8)
    rows = np.hstack([rows, np.zeros((h, pad), np.uint8)])
    return SimpleNamespace(
        height=h, width=w, encoding=encoding, is_bigendian=int(big), step=rows.shape[1], data=rows.ravel()
    )


def test_colour_encodings_become_bgr():
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 255, (5, 7, 3), dtype=np.uint8)
    np.testing.assert_array_equal(decode_image(_raw(bgr, "bgr8")), bgr)
    np.testing.assert_array_equal(decode_image(_raw(bgr[:, :, ::-1], "rgb8")), bgr)
    bgra = np.dstack([bgr, np.full((5, 7), 9, np.uint8)])
    np.testing.assert_array_equal(decode_image(_raw(bgra, "bgra8")), bgr)
    rgba = np.dstack([bgr[:, :, ::-1], np.full((5, 7), 9, np.uint8)])
    np.testing.assert_array_equal(decode_image(_raw(rgba, "rgba8")), bgr)
    # rows padded to a larger step (some drivers align rows)
    np.testing.assert_array_equal(decode_image(_raw(bgr, "bgr8", pad=3)), bgr)


def test_mono_and_depth_encodings():
    mono = np.arange(35, dtype=np.uint8).reshape(5, 7)
    np.testing.assert_array_equal(decode_image(_raw(mono, "mono8", pad=1)), mono)
    depth = (np.arange(35, dtype=np.uint16) * 1500).reshape(5, 7)
    out = decode_image(_raw(depth, "16UC1"))
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, depth)
    np.testing.assert_array_equal(decode_image(_raw(depth, "mono16", big=True)), depth)
    f = np.linspace(0.1, 3.0, 35, dtype=np.float32).reshape(5, 7)
    np.testing.assert_array_equal(decode_image(_raw(f, "32FC1")), f)


def test_compressed_and_errors():
    import cv2

    img = np.random.default_rng(1).integers(0, 255, (8, 8, 3), dtype=np.uint8)
    ok, png = cv2.imencode(".png", img)
    np.testing.assert_array_equal(decode_image(SimpleNamespace(format="png", data=png.ravel())), img)
    with pytest.raises(ValueError, match="cannot decode a 'jpeg' compressed image of 3 bytes"):
        decode_image(SimpleNamespace(format="jpeg", data=np.array([1, 2, 3], np.uint8)))
    with pytest.raises(ValueError, match="encoding 'bayer_rggb8' is not supported"):
        decode_image(_raw(np.zeros((2, 2), np.uint8), "bayer_rggb8"))
