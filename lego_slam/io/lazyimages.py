"""Lazy camera images of a bag: one kept-open source, time-range reads, decoding on demand."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..core.errors import RecordingError
from .decode import decode_image
from .source import SharedSource, wrap_error

_RUN_GAP = 16  # images closer than this (in frames) are fetched with one range read


def image_loader(shared: SharedSource, path: Path, topic: str, msgtype: str, log_ns: np.ndarray):
    """``ImageStream.loader`` for one image topic.

    Parameters
    ----------
    shared : SharedSource
        The recording's bag, opened on first use and kept open.
    path : Path
        The bag, for error messages.
    topic, msgtype : str
    log_ns : (N,) int64
        Bag log time of every image of the topic, sorted (the stream's index order).

    Returns
    -------
    callable
        ``load(indices)`` yielding ``(index, message)`` in increasing index
        order.  Indices are grouped into runs (gaps of at most 16 frames) and
        each run is one time-range read, so only the chunks holding the
        requested frames are read.
    """

    def load(indices) -> Iterator[tuple[int, object]]:
        idx = sorted(set(int(i) for i in indices))
        if not idx:
            return
        runs, cur = [], [idx[0]]
        for i in idx[1:]:
            if i - cur[-1] <= _RUN_GAP:
                cur.append(i)
            else:
                runs.append(cur)
                cur = [i]
        runs.append(cur)
        try:
            src = shared.get()
        except RecordingError:
            raise
        except Exception as exc:
            raise wrap_error(path, f"cannot reopen the bag to read images of {topic}", exc) from None
        conns = [c for c in src.connections if c.topic == topic]
        for run in runs:
            wanted = set(run)
            t0, t1 = int(log_ns[run[0]]), int(log_ns[run[-1]])
            k = int(np.searchsorted(log_ns, t0, side="left"))
            try:
                for _, _, raw in src.messages(conns, start=t0, stop=t1 + 1):
                    if k in wanted:
                        yield k, src.deserialize(raw, msgtype)
                    k += 1
                    if k > run[-1]:
                        break
            except RecordingError:
                raise
            except Exception as exc:
                raise wrap_error(path, f"cannot read image {k} of {topic}", exc) from None

    return load


def image_decoder(topic: str, path: Path):
    """``ImageStream.decoder``: :func:`~lego_slam.io.decode.decode_image`, errors as RecordingError naming the bag."""

    def decode(msg) -> np.ndarray:
        try:
            return decode_image(msg)
        except ValueError as exc:
            raise RecordingError(f"{path.name}: {topic}: {exc}") from None

    return decode
