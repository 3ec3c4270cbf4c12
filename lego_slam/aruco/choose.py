"""Which ArUco dictionary a camera's images show, when nobody said.

:func:`detect_dictionary` runs the detector of every candidate dictionary on a
few pairs of neighbouring frames and counts the sightings whose id is seen in
both frames of its pair: a printed marker stays in view from one frame to the
next, a false detection (a pattern that happens to decode) rarely does.  The
dictionary with the most such sightings wins.  Dictionaries of one family tie
(``DICT_4X4_100`` holds the first 100 codes of ``DICT_4X4_1000``): a few
frames see only some of the ids, so of those the smallest with room for twice
the largest id seen is taken (markers are numbered from 0; a smaller
dictionary decodes fewer false markers), else the largest.

Examples
--------
>>> import cv2, numpy as np
>>> img = np.full((200, 200), 255, np.uint8)
>>> img[50:150, 50:150] = cv2.aruco.generateImageMarker(get_dictionary("DICT_5X5_50"), 3, 100)
>>> detect_dictionary([img, img], pairs=1).name
'DICT_5X5_50'
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import MarkerError
from .detect import MarkerDetector
from .dictionary import dictionary_names, get_dictionary

__all__ = ["DictionaryChoice", "detect_dictionary", "sample_pairs"]


@dataclass(frozen=True)
class DictionaryChoice:
    """The dictionary :func:`detect_dictionary` chose and what it saw.

    Attributes
    ----------
    name : str — the dictionary (``"DICT_4X4_100"``)
    sightings : int — its markers seen in both frames of a pair
    ids : tuple of int — their distinct ids
    scores : dict — sightings of every candidate (name → count)
    frames : int — frames looked at
    """

    name: str
    sightings: int
    ids: tuple[int, ...]
    scores: dict = field(default_factory=dict, compare=False)
    frames: int = 0

    def describe(self) -> str:
        """One sentence for the user: which dictionary, on what evidence."""
        return (
            f"ArUco dictionary {self.name} detected ({self.sightings} sightings of {len(self.ids)} markers "
            f"in {self.frames} sample frames); give --dictionary to choose another"
        )


def sample_pairs(n_frames: int, pairs: int = 4) -> list[int]:
    """Frame indices of ``pairs`` pairs of neighbouring frames spread over ``n_frames`` (sorted, distinct)."""
    if n_frames <= 0:
        return []
    starts = np.unique(np.linspace(0, max(n_frames - 2, 0), max(int(pairs), 1)).round().astype(int))
    return sorted({int(k) for s in starts for k in (s, s + 1) if k < n_frames})


def _size(name: str) -> int:
    return int(get_dictionary(name).bytesList.shape[0])


def detect_dictionary(
    images: Sequence[np.ndarray],
    names: Sequence[str] | None = None,
    *,
    pairs: int | None = None,
    source: str = "images",
) -> DictionaryChoice:
    """The dictionary whose markers ``images`` show.

    Parameters
    ----------
    images : sequence of (H, W[, 3]) uint8
        Frames in pairs of neighbours: ``images[2k]`` and ``images[2k + 1]``
        (an odd last frame pairs with itself).
    names : sequence of str, optional
        Candidate dictionaries (default every predefined one of OpenCV).
    pairs : int, optional
        Only the first ``pairs`` pairs (default all).
    source : str
        Names the images in the error.

    Raises
    ------
    MarkerError
        No candidate sees a marker in both frames of any pair (the message
        says how many frames were looked at).
    """
    frames = list(images)
    if pairs is not None:
        frames = frames[: 2 * int(pairs)]
    groups = [frames[k : k + 2] for k in range(0, len(frames), 2)]
    scores, seen = {}, {}
    for name in names or dictionary_names():
        detector = MarkerDetector(name, refinement="none")
        count, ids = 0, set()
        for group in groups:
            found = [set(detector.detect(img).ids.tolist()) for img in group]
            both = set.intersection(*found) if found else set()
            count += len(both)
            ids |= both
        scores[name], seen[name] = count, ids
    best = max(scores.values(), default=0)
    if best == 0:
        raise MarkerError(
            f"{source}: no ArUco marker of any of {len(scores)} dictionaries seen in {len(frames)} sample "
            "frames; give --dictionary (and check that the camera sees the markers)"
        )
    tied = sorted((n for n, c in scores.items() if c == best), key=lambda n: (_size(n), n))
    room = [n for n in tied if _size(n) >= 2 * (max(seen[n]) + 1)]
    name = room[0] if room else tied[-1]
    return DictionaryChoice(name, best, tuple(sorted(seen[name])), scores, len(frames))
