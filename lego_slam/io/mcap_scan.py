"""Read an MCAP file record by record when its summary is missing (an interrupted recording).

rosbag2 writes an MCAP file's index, statistics and footer only when the
recording is closed.  A recorder that crashed or lost power leaves a file
with intact chunks but no end, which rosbags refuses ("File end magic is
invalid").  :class:`McapScanSource` walks the records from the start
(opcode ``uint8``, length ``uint64``, content): schemas (``0x03``), channels
(``0x04``), messages (``0x05``) and chunks (``0x06``, compression ``""``,
``lz4`` or ``zstd``), builds its own index and stops at the first record
that is cut short.  The input is only read; ``mcap recover`` (mcap CLI)
writes a repaired copy for other tools.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.errors import RecordingError
from .record_index import IndexedMessages

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02


class McapChannel(NamedTuple):
    """One channel: topic, message type and its definition (from the schema)."""

    id: int
    topic: str
    msgtype: str
    encoding: str
    schema_encoding: str
    schema: str
    msgcount: int


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    if pos + 4 + n > len(buf):
        raise ValueError("string overruns its record")
    return bytes(buf[pos + 4 : pos + 4 + n]).decode("utf-8", "replace"), pos + 4 + n


def _decompress(kind: str, data: bytes) -> bytes:
    if kind == "":
        return data
    from rosbags.rosbag2.storage_mcap import DECOMPRESSORS  # rosbags: slow to import

    if kind not in DECOMPRESSORS:
        raise ValueError(f"unknown chunk compression {kind!r}")
    return DECOMPRESSORS[kind](data, 0)


class McapScanSource(IndexedMessages):
    """An MCAP file read without its summary section (see the module docstring)."""

    storage = "mcap"
    cdr = True

    def __init__(self, path: Path) -> None:
        # rosbags: slow to import
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        self.path = path
        self.warnings: list[str] = []
        self.complete = False
        self._chunks: list[
            tuple[int, int, str]
        ] = []  # file offset of the compressed records, length, compression
        schemas: dict[int, tuple[str, str, str]] = {}
        channels: dict[int, tuple[str, int, str]] = {}
        index: list[
            tuple[int, int, int, int, int]
        ] = []  # log time, channel, chunk (-1: file), offset, length
        size = os.path.getsize(path)
        with open(path, "rb") as f:
            if f.read(8) != MAGIC:
                raise RecordingError(f"{path.name}: not an MCAP file (bad magic)")
            pos = 8
            while pos + 9 <= size:
                f.seek(pos)
                op, length = struct.unpack("<BQ", f.read(9))
                start = pos + 9
                if start + length > size:
                    self.warnings.append(
                        f"the file is cut short: the record at byte {pos} needs {start + length - size} more bytes; "
                        "the messages before the cut were read"
                    )
                    break
                if op == OP_CHUNK:
                    head = f.read(min(length, 40 + 4096))
                    try:
                        kind, p = _string(head, 28)
                        (rec_len,) = struct.unpack_from("<Q", head, p)
                        data_pos = start + p + 8
                        chunk_no = len(self._chunks)
                        self._chunks.append((data_pos, rec_len, kind))
                        f.seek(data_pos)
                        raw = _decompress(kind, f.read(rec_len))
                        self._scan(memoryview(raw), chunk_no, None, schemas, channels, index)
                    except (ValueError, struct.error, RuntimeError, OSError) as exc:
                        self.warnings.append(f"chunk at byte {pos} is damaged ({exc}); skipped")
                elif op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                    buf = f.read(length)
                    rec = struct.pack("<BQ", op, length) + buf
                    self._scan(memoryview(rec), -1, start - 9, schemas, channels, index)
                elif op in (OP_DATA_END, OP_FOOTER):
                    self.complete = True
                    break
                pos = start + length
        if not channels:
            raise RecordingError(f"{path.name}: no channel records found; the MCAP file is empty or corrupt")
        counts: dict[int, int] = {}
        for row in index:
            counts[row[1]] = counts.get(row[1], 0) + 1
        store = get_typestore(Stores.ROS2_JAZZY)
        self.connections = []
        types: dict = {}
        for cid, (topic, sid, enc) in sorted(channels.items()):
            name, s_enc, data = schemas.get(sid, ("", "", ""))
            self.connections.append(McapChannel(cid, topic, name, enc, s_enc, data, counts.get(cid, 0)))
            if name and name not in store.fielddefs and data:
                try:
                    if s_enc == "ros2msg":
                        types.update(get_types_from_msg(data, name))
                    elif s_enc in ("ros2idl", "omgidl"):
                        sep = "=" * 80 + "\n"
                        parts = data.split(sep)[1:] if data.startswith(sep) else [data]
                        for part in parts:
                            types.update(
                                get_types_from_idl(
                                    part.split("\n", 1)[1] if part.startswith("IDL:") else part
                                )
                            )
                except Exception as exc:  # an unparsable definition leaves that topic unreadable, no more
                    self.warnings.append(f"{topic}: cannot parse the schema of {name} ({exc})")
        store.register(types)
        self.typestore = store
        arr = np.asarray(index, dtype=np.int64).reshape(-1, 5)
        self._index = arr[np.argsort(arr[:, 0], kind="stable")]
        self._cache: tuple[int, bytes] = (-1, b"")

    @staticmethod
    def _scan(buf, chunk_no, file_base, schemas, channels, index) -> None:
        pos, end = 0, len(buf)
        while pos + 9 <= end:
            op, length = struct.unpack_from("<BQ", buf, pos)
            start = pos + 9
            if start + length > end:
                raise ValueError(f"record at offset {pos} of a chunk is cut short")
            if op == OP_SCHEMA:
                (sid,) = struct.unpack_from("<H", buf, start)
                name, p = _string(buf, start + 2)
                enc, p = _string(buf, p)
                (n,) = struct.unpack_from("<I", buf, p)
                schemas[sid] = (name, enc, bytes(buf[p + 4 : p + 4 + n]).decode("utf-8", "replace"))
            elif op == OP_CHANNEL:
                cid, sid = struct.unpack_from("<HH", buf, start)
                topic, p = _string(buf, start + 4)
                enc, p = _string(buf, p)
                channels[cid] = (topic, sid, enc)
            elif op == OP_MESSAGE:
                cid, _seq, log_time = struct.unpack_from("<HIQ", buf, start)
                data = start + 22
                off = data if file_base is None else file_base + data
                index.append((log_time, cid, chunk_no, off, length - 22))
            pos = start + length

    def _chunk(self, no: int) -> bytes:
        if self._cache[0] != no:
            data_pos, n, kind = self._chunks[no]
            with open(self.path, "rb") as f:
                f.seek(data_pos)
                self._cache = (no, _decompress(kind, f.read(n)))
        return self._cache[1]

    def deserialize(self, raw: bytes, msgtype: str) -> object:
        return self.typestore.deserialize_cdr(raw, msgtype)
