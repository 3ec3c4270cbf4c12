"""ROS 2 bags: a folder with ``metadata.yaml`` (mcap or sqlite3), or a bare ``.mcap`` / ``.db3`` file.

Read through rosbags' ``AnyReader`` with the Jazzy typestore as fallback for
bags without embedded message definitions; see :mod:`lego_slam.io.rosbag`
for what is read and how images stay lazy.

Interrupted recordings are read as far as they go, with a note in
``Recording.warnings``:

* a bag folder without ``metadata.yaml`` (rosbag2 writes it on close), or
  with one rosbags cannot use: its single storage file is read directly;
* an MCAP file without its summary and footer: read record by record
  (:mod:`lego_slam.io.mcap_scan`).

A damaged sqlite3 file is an error (sqlite has no record layout to walk).
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import RecordingError
from .mcap_scan import McapScanSource
from .recording import Recording
from .rosbag import AnyReaderSource, read_bag
from .source import wrap_error


def _storage_file(path: Path) -> Path | None:
    files = sorted(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
    return files[0] if len(files) == 1 else None


def read_ros2(path: str | Path) -> Recording:
    """Open a ROS 2 bag (folder, ``.mcap`` or ``.db3``) as a :class:`Recording` (format ``"ros2"``)."""
    path = Path(path)
    notes: list[str] = []
    target = path
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        single = _storage_file(path)
        if single is None:
            raise RecordingError(
                f"{path.name}: bag folder without metadata.yaml and with several storage files; "
                "run 'ros2 bag reindex' on it, or open one file"
            )
        notes.append(
            f"metadata.yaml is missing (recording interrupted?); read {single.name} directly. "
            "'ros2 bag reindex' rewrites it"
        )
        target = single
    try:
        src = AnyReaderSource(target)
    except Exception as exc:  # rosbags' many error types: decide below whether another way can help
        single = _storage_file(target) if target.is_dir() else None
        if single is not None:  # the folder's metadata.yaml is unusable: try its storage file alone
            try:
                alone = AnyReaderSource(single)
            except Exception:
                pass
            else:
                notes.append(
                    f"the bag's metadata.yaml cannot be used ({type(exc).__name__}: {str(exc).strip()}); "
                    f"read {single.name} directly. 'ros2 bag reindex' rewrites it"
                )
                return read_bag(path, "ros2", lambda: AnyReaderSource(single), warnings=notes, source=alone)
        mcap = single if single is not None else target
        if mcap.suffix != ".mcap":
            return read_bag(path, "ros2", lambda: AnyReaderSource(target), warnings=notes)
        return _read_scanned(path, mcap, exc, notes)
    return read_bag(path, "ros2", lambda: AnyReaderSource(target), warnings=notes, source=src)


def _read_scanned(path: Path, mcap: Path, exc: BaseException, notes: list[str]) -> Recording:
    try:
        scan = McapScanSource(mcap)
    except Exception as exc2:
        err = wrap_error(path, "cannot open the bag; it is truncated, corrupt or not a bag", exc)
        raise RecordingError(f"{err} (reading the records one by one failed too: {exc2})") from None
    if not len(scan._index):
        raise wrap_error(
            path, "cannot open the bag; it is truncated or corrupt and holds no readable message", exc
        )
    what = (
        "has no summary and footer (recording interrupted?)"
        if not scan.complete
        else "could not be opened by rosbags"
    )
    notes.append(
        f"{mcap.name} {what} ({type(exc).__name__}: {str(exc).strip()}); its {len(scan._index)} messages "
        "were found by reading the records one by one. 'mcap recover' writes a repaired copy"
    )
    notes.extend(scan.warnings)
    rec = read_bag(path, "ros2", lambda: scan, warnings=notes, source=scan)
    rec.metadata["index"] = "rebuilt by scanning the records"
    return rec
