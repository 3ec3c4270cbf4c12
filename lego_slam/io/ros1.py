"""ROS 1 bags (format 2.0), through rosbags, with a tolerant fallback for broken indexes.

rosbags reads a bag through its index (the connection, chunk-info and
index-data records at the end of the file).  Bags whose recording was cut
short, or written by old tools, often have a broken index: rosbags then
stops (e.g. ``AssertionError`` in ``read_index_data``).  The kit then reads
the bag a second way, :class:`Ros1ScanSource`: it walks every record from
the start of the file (header length, header fields, data length, data),
decompresses each chunk (``none``, ``bz2``, ``lz4``), and builds its own
index of the message-data records (op ``0x02``) and connection records
(op ``0x07``).  The index records are ignored.  The input file is only
read, never modified; ``Recording.warnings`` says that the index was
rebuilt and that ``rosbag reindex`` repairs the file for other tools.
"""

from __future__ import annotations

import bz2
import os
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import lz4.frame
import numpy as np

from ..core.errors import RecordingError
from .record_index import IndexedMessages
from .recording import Recording
from .rosbag import AnyReaderSource, read_bag

_MAGIC = b"#ROSBAG V2.0\n"
OP_MSG_DATA, OP_BAG_HEADER, OP_INDEX, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = (
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x07,
)


class Ros1Connection(NamedTuple):
    """One connection record (topic, normalised ROS 2 style type name, definition)."""

    id: int
    topic: str
    msgtype: str
    md5sum: str
    msgdef: str
    msgcount: int


def parse_header(buf: bytes | memoryview) -> dict[str, bytes]:
    """ROS 1 record header ``(uint32 len, b"name=value")*`` → ``{name: value}``."""
    fields = {}
    pos, end = 0, len(buf)
    while pos + 4 <= end:
        (n,) = struct.unpack_from("<I", buf, pos)
        pos += 4
        if pos + n > end:
            raise ValueError(f"header field of {n} bytes overruns the header ({end - pos} left)")
        field = bytes(buf[pos : pos + n])
        pos += n
        name, sep, value = field.partition(b"=")
        if not sep:
            raise ValueError(f"header field without '=': {field[:20]!r}")
        fields[name.decode("latin-1")] = value
    return fields


def _time_ns(value: bytes) -> int:
    sec, nsec = struct.unpack("<II", value)
    return sec * 1_000_000_000 + nsec


def _decompress(kind: str, data: bytes, size: int, *, partial: bool = False) -> bytes:
    """Chunk data → records.  ``partial``: return what decompresses of a truncated chunk."""
    if kind == "none":
        return data
    if kind == "bz2":
        if not partial:
            return bz2.decompress(data)
        d = bz2.BZ2Decompressor()
        try:
            return d.decompress(data)
        except (OSError, EOFError):
            return b""
    if kind == "lz4":
        if not partial:
            return lz4.frame.decompress(data)
        d = lz4.frame.LZ4FrameDecompressor()
        try:
            return d.decompress(data)
        except RuntimeError:
            return b""
    raise ValueError(f"unknown chunk compression {kind!r}")


def _records(buf: bytes | memoryview, base: int = 0) -> Iterator[tuple[dict, int, int]]:
    """Records of a byte buffer: ``(header fields, data offset, data length)``; stops at a short record."""
    pos, end = 0, len(buf)
    while pos + 4 <= end:
        (hl,) = struct.unpack_from("<I", buf, pos)
        if pos + 8 + hl > end:
            raise EOFError(f"record at byte {base + pos} is cut short (header of {hl} bytes)")
        header = parse_header(buf[pos + 4 : pos + 4 + hl])
        (dl,) = struct.unpack_from("<I", buf, pos + 4 + hl)
        data = pos + 8 + hl
        if data + dl > end:
            raise EOFError(f"record at byte {base + pos} is cut short (data of {dl} bytes)")
        yield header, data, dl
        pos = data + dl


class Ros1ScanSource(IndexedMessages):
    """A ROS 1 bag read record by record, ignoring its index (see the module docstring)."""

    storage = None
    cdr = False

    def __init__(self, path: Path) -> None:
        from rosbags.typesys import Stores, get_typestore  # rosbags: slow to import
        from rosbags.typesys.msg import get_types_from_msg, normalize_msgtype  # rosbags: slow to import

        self.path = path
        self.warnings: list[str] = []
        self._repaired = 0
        self._chunks: list[
            tuple[int, int, str, int, bool]
        ] = []  # data offset, length, compression, size, cut
        index: list[tuple[int, int, int, int, int]] = []  # t_ns, conn, chunk (-1: file), offset, length
        conns: dict[int, tuple[str, str, str, str]] = {}
        size = os.path.getsize(path)
        with open(path, "rb") as f:
            if f.read(len(_MAGIC)) != _MAGIC:
                raise RecordingError(f"{path.name}: not a ROS 1 bag of format 2.0 (bad magic line)")
            pos = len(_MAGIC)
            while pos + 4 <= size:
                f.seek(pos)
                head = f.read(4)
                (hl,) = struct.unpack("<I", head)
                hbuf = f.read(hl)
                dlb = f.read(4)
                if len(hbuf) < hl or len(dlb) < 4:
                    self.warnings.append(f"the bag is cut short at byte {pos}; read what precedes")
                    break
                (dl,) = struct.unpack("<I", dlb)
                data_pos = pos + 8 + hl
                try:
                    header = parse_header(hbuf)
                    op = header["op"][0]
                except (ValueError, KeyError, IndexError) as exc:
                    self.warnings.append(
                        f"corrupt record header at byte {pos} ({exc}); the {size - pos} bytes from there were not read"
                    )
                    break
                if op == OP_INDEX:
                    dl = self._index_length(f, header, dl, data_pos, size, pos)
                cut = data_pos + dl > size
                if cut:
                    self.warnings.append(
                        f"the bag is cut short: the record at byte {pos} needs {data_pos + dl - size} more bytes; "
                        "the messages before the cut were read"
                    )
                    dl = size - data_pos
                if op == OP_CHUNK:
                    kind = header.get("compression", b"none").decode()
                    usize = struct.unpack("<I", header["size"])[0]
                    chunk_no = len(self._chunks)
                    self._chunks.append((data_pos, dl, kind, usize, cut))
                    try:
                        raw = _decompress(kind, f.read(dl), usize, partial=cut)
                    except (ValueError, OSError, RuntimeError, EOFError) as exc:
                        raw = b""
                        self.warnings.append(
                            f"chunk at byte {pos} cannot be decompressed ({exc}); its messages were skipped"
                        )
                    try:
                        for h, off, n in _records(memoryview(raw), data_pos):
                            self._record(h, off, n, chunk_no, raw, conns, index)
                    except (EOFError, ValueError, KeyError, struct.error) as exc:
                        if not cut:
                            self.warnings.append(
                                f"chunk at byte {pos} is damaged ({exc}); the messages before the damage were read"
                            )
                elif op in (OP_CONNECTION, OP_MSG_DATA) and not cut:
                    data = f.read(dl)
                    self._record(header, 0, dl, -1, data, conns, index, file_pos=data_pos)
                if cut:
                    break
                pos = data_pos + dl
        if not conns:
            raise RecordingError(f"{path.name}: no connection records found; the bag is empty or corrupt")
        counts: dict[int, int] = {}
        for row in index:
            counts[row[1]] = counts.get(row[1], 0) + 1
        self.connections = [
            Ros1Connection(cid, topic, normalize_msgtype(typ), md5, msgdef, counts.get(cid, 0))
            for cid, (topic, typ, md5, msgdef) in sorted(conns.items())
        ]
        arr = np.asarray(index, dtype=np.int64).reshape(-1, 5)
        self._index = arr[np.argsort(arr[:, 0], kind="stable")]
        store = get_typestore(Stores.ROS1_NOETIC)
        types = {}
        for c in self.connections:
            if c.msgdef:
                try:
                    types.update(get_types_from_msg(c.msgdef, c.msgtype))
                except Exception as exc:  # a definition rosbags cannot parse: that topic stays unreadable
                    self.warnings.append(
                        f"{c.topic}: cannot parse the message definition of {c.msgtype} ({exc})"
                    )
        store.register(types)
        self.typestore = store
        self._cache: tuple[int, bytes] = (-1, b"")

    def _index_length(self, f, header: dict, dl: int, data_pos: int, size: int, pos: int) -> int:
        """Data length of an index-data record: ``count * 12`` when the declared length is wrong.

        Version-1 index records hold ``count`` entries of 12 bytes (time, offset).
        Some writers declared a longer data length than they wrote; the true
        length is the one after which the next record header parses.
        """
        try:
            count = struct.unpack("<I", header["count"])[0]
            ver = struct.unpack("<I", header["ver"])[0]
        except (KeyError, struct.error):
            return dl
        true = count * 12
        if ver != 1 or dl == true or self._header_ok(f, data_pos + dl, size):
            return dl
        if not self._header_ok(f, data_pos + true, size):
            return dl
        self._repaired += 1
        if self._repaired == 1:
            self.warnings.append(
                f"index record at byte {pos} declares {dl} data bytes but holds {count} entries ({true} bytes); "
                "read past it using the entry count"
            )
        return true

    @staticmethod
    def _header_ok(f, at: int, size: int) -> bool:
        """Whether a record header that parses (and has an ``op``) starts at byte ``at`` (or the file ends there)."""
        if at == size:
            return True
        if at + 8 > size:
            return False
        f.seek(at)
        (hl,) = struct.unpack("<I", f.read(4))
        if at + 8 + hl > size:
            return False
        try:
            return "op" in parse_header(f.read(hl))
        except ValueError:
            return False

    @staticmethod
    def _record(header, off, n, chunk_no, buf, conns, index, file_pos=None) -> None:
        op = header.get("op", b"\x00")[0]
        if op == OP_CONNECTION:
            cid = struct.unpack("<I", header["conn"])[0]
            topic = header["topic"].decode("utf-8", "replace")
            ch = parse_header(buf[off : off + n])
            conns.setdefault(
                cid,
                (
                    topic,
                    ch.get("type", b"").decode(),
                    ch.get("md5sum", b"").decode(),
                    ch.get("message_definition", b"").decode("utf-8", "replace"),
                ),
            )
        elif op == OP_MSG_DATA:
            cid = struct.unpack("<I", header["conn"])[0]
            t = _time_ns(header["time"])
            index.append((t, cid, chunk_no, off if file_pos is None else file_pos, n))

    def _chunk(self, no: int) -> bytes:
        if self._cache[0] != no:
            data_pos, dl, kind, usize, cut = self._chunks[no]
            with open(self.path, "rb") as f:
                f.seek(data_pos)
                self._cache = (no, _decompress(kind, f.read(dl), usize, partial=cut))
        return self._cache[1]

    def deserialize(self, raw: bytes, msgtype: str) -> object:
        return self.typestore.deserialize_ros1(raw, msgtype)


def _describe(exc: BaseException) -> str:
    """``"AssertionError in read_index_data"`` or ``"ReaderError: message"``."""
    text = str(exc).strip()
    if text:
        return f"{type(exc).__name__}: {text}"
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    where = f" in {tb.tb_frame.f_code.co_name}" if tb is not None else ""
    return f"{type(exc).__name__}{where}"


def read_ros1(path: str | Path) -> Recording:
    """Open a ROS 1 bag as a :class:`Recording` (format ``"ros1"``).

    rosbags is tried first; if it cannot read the bag (a broken index, a
    damaged chunk), the bag is read record by record (:class:`Ros1ScanSource`)
    and ``Recording.warnings`` says so.
    """
    path = Path(path)
    try:
        src = AnyReaderSource(path)
    except Exception as exc:  # rosbags raises AssertionError, ReaderError, struct.error ... on broken bags
        first_error = _describe(exc)
    else:
        try:
            return read_bag(path, "ros1", lambda: AnyReaderSource(path), source=src)
        except RecordingError as exc:  # index fine, a chunk broken: the record scan may still read the rest
            first_error = str(exc).split(": ", 1)[-1]

    try:
        scan = Ros1ScanSource(path)
    except RecordingError:
        raise
    except Exception as exc:
        raise RecordingError(
            f"{path.name}: cannot read the ROS 1 bag: rosbags failed ({first_error}) and reading the records "
            f"one by one failed too ({type(exc).__name__}: {exc}); the file is corrupt"
        ) from None
    notes = [
        f"rosbags could not read the bag ({first_error}); its {len(scan._index)} messages were found "
        "by reading the records one by one. 'rosbag reindex' repairs a broken index for other tools",
        *scan.warnings,
    ]
    # the scanned index also serves the lazy images
    rec = read_bag(path, "ros1", lambda: scan, warnings=notes, source=scan)
    rec.metadata["index"] = "rebuilt by scanning the records"
    return rec
