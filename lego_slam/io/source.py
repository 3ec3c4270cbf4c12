"""The bag-source protocol shared by the readers, the kept-open source for lazy images, error wrapping."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Protocol

from ..core.errors import RecordingError


class BagSource(Protocol):
    """What :func:`read_bag` needs from an open bag (rosbags ``AnyReader`` or the kit's ROS 1 scanner)."""

    connections: list
    storage: str | None

    def messages(self, connections, start: int | None = None, stop: int | None = None) -> Iterator[tuple]: ...

    def deserialize(self, raw: bytes, msgtype: str) -> object: ...

    def close(self) -> None: ...


class SharedSource:
    """One open :class:`BagSource` kept for the lazy image reads of a recording.

    Opening a bag costs rosbags a metadata parse (see docs/benchmarks/io.md), so the
    source opened to read the recording stays open while it has images, and
    is reopened on demand after :meth:`close` (``Recording.close()``).
    """

    def __init__(self, open_source: Callable[[], BagSource], src: BagSource | None = None) -> None:
        self._open = open_source
        self._src = src

    def get(self) -> BagSource:
        if self._src is None:
            self._src = self._open()
        return self._src

    def close(self) -> None:
        src, self._src = self._src, None
        if src is not None:
            try:
                src.close()
            except Exception:  # closing a broken bag can fail again; nothing to report
                pass


def wrap_error(path: Path, what: str, exc: BaseException) -> RecordingError:
    """A :class:`RecordingError` naming the file, what failed, the library error and a repair hint."""
    detail = str(exc).strip() or type(exc).__name__
    hint = ""
    if "end magic" in detail or "magic" in detail.lower() and path.suffix != ".bag":
        hint = (
            "; an mcap file without its end (recording interrupted?) can be repaired with "
            "'mcap recover IN.mcap -o OUT.mcap' (mcap CLI) or 'ros2 bag reindex'"
        )
    elif "malformed" in detail:
        hint = "; try 'sqlite3 IN.db3 .recover | sqlite3 OUT.db3' and 'ros2 bag reindex'"
    elif "metadata" in detail.lower():
        hint = "; 'ros2 bag reindex BAG_FOLDER' rewrites metadata.yaml from the storage files"
    return RecordingError(f"{path.name}: {what} ({type(exc).__name__}: {detail}){hint}")
