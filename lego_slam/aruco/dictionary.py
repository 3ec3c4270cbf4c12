"""OpenCV's predefined ArUco dictionaries, by name (what both :mod:`.detect` and :mod:`.edges` need)."""

from __future__ import annotations

import cv2

from ..core.errors import MarkerError


def dictionary_names() -> list[str]:
    """Names of OpenCV's predefined dictionaries (``"DICT_6X6_250"``, ...)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n == n.upper())


def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    """A predefined dictionary by name; raises :class:`MarkerError` listing the valid names."""
    key = str(name).strip().upper()
    if not key.startswith("DICT_"):
        key = "DICT_" + key
    if key not in dictionary_names():
        raise MarkerError(f"unknown ArUco dictionary {name!r}; known: {', '.join(dictionary_names())}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, key))
