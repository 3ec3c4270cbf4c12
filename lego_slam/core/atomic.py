"""Atomic output files and folders: write to a temporary sibling, then rename over the target.

A reader never sees a half-written file, and an error half-way leaves any
previous file untouched.  A folder output (``atomic_path(..., directory=True)``)
is built beside its target and renamed into place as a whole;
:func:`atomic_files` does the same for a set of sibling files (a map's YAML,
PGM and parameters).  A failed write (disk full, no permission) becomes an
:class:`OutputPathError` naming the target, not the temporary path.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import OutputPathError

__all__ = [
    "OutputPathError",
    "atomic_files",
    "atomic_path",
    "check_output_folder",
    "check_target",
    "write_text",
]


def check_target(target: str | os.PathLike[str], *, directory: bool = False) -> Path:
    """Raise :class:`OutputPathError` unless ``target`` can become a file (or a folder); return it as a Path.

    A file target must not be an existing folder; a folder target
    (``directory=True``) must not be an existing file; the parent must be a
    folder or not exist yet.  Nothing is created.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> check_target(d / "out.txt") == d / "out.txt"
    True
    >>> check_target(d)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lego_slam.core.errors.OutputPathError: ...: is a folder; give a file name
    """
    target = Path(target)
    if not directory and target.is_dir():
        raise OutputPathError(f"{target}: is a folder; give a file name")
    if target.exists() and not target.is_dir() and not target.is_file():
        raise OutputPathError(f"{target}: is not a regular file (a device, pipe or socket); give a file name")
    if directory and target.exists() and not target.is_dir():
        raise OutputPathError(f"{target}: is a file; give a folder name")
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputPathError(f"{target}: {parent} is a file, not a folder")
            break
    return target


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], *, directory: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; move it onto ``target`` on success.

    Parameters
    ----------
    target : path
        Final file (or folder, with ``directory=True``) to create or replace.
    directory : bool
        The output is a folder (e.g. a ROS 2 bag folder) rather than a file.

    Raises
    ------
    OutputPathError
        ``target`` is a folder where a file is expected (or a file where a
        folder is), or its parent is a file; checked before anything is written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "out.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "out.txt").read_text()
    'hello'
    """
    target = check_target(target, directory=directory)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmpdir = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    except OutputPathError:
        raise
    except OSError as exc:
        raise _write_error(target, exc) from None
    tmp = tmpdir / target.name
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"nothing was written to {tmp} for {target}")
        _move_into_place(tmp, target, directory)
    except OutputPathError:
        raise
    except OSError as exc:
        raise _write_error(target, exc) from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def _write_error(target: Path, exc: OSError) -> OutputPathError:
    """One-line error for a failed write of ``target`` (disk full, no permission, read-only)."""
    return OutputPathError(f"{target}: cannot write it ({exc.strerror or type(exc).__name__})")


def _move_into_place(tmp: Path, target: Path, directory: bool) -> None:
    """Rename ``tmp`` onto ``target`` (a folder: the old one moves aside first and is removed after)."""
    if directory and target.exists():
        backup = target.with_name(f".{target.name}.old")
        shutil.rmtree(backup, ignore_errors=True)
        os.replace(target, backup)
        try:
            os.replace(tmp, target)
        except OSError:
            os.replace(backup, target)  # put the old output back
            raise
        shutil.rmtree(backup, ignore_errors=True)
        return
    try:
        os.replace(tmp, target)
    except (IsADirectoryError, NotADirectoryError):  # appeared while writing
        check_target(target, directory=directory)
        raise


@contextlib.contextmanager
def atomic_files(*targets: str | os.PathLike[str]) -> Iterator[list[Path]]:
    """Yield temporary paths for sibling files that belong together; move them all into place on success.

    The temporary paths share one temporary folder and keep the targets'
    names, so a writer that puts a file beside another (a map's PGM beside
    its YAML) writes the right temporary file.  Every file is written in
    full before the first rename, so a failure while writing leaves all the
    old files untouched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_files(d / "a.txt", d / "b.txt") as (a, b):
    ...     _ = a.write_text("A"), b.write_text("B")
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']
    """
    paths = [check_target(t) for t in targets]
    parent = paths[0].parent
    if any(p.parent != parent for p in paths):
        raise ValueError(f"atomic_files: the files must share one folder, got {[str(p) for p in paths]}")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmpdir = Path(tempfile.mkdtemp(prefix=f".{paths[0].name}.", suffix=".tmp", dir=parent))
    except OSError as exc:
        raise _write_error(paths[0], exc) from None
    try:
        yield [tmpdir / p.name for p in paths]
        for p in paths:
            if not (tmpdir / p.name).exists():
                raise FileNotFoundError(f"nothing was written to {tmpdir / p.name} for {p}")
        for p in paths:
            _move_into_place(tmpdir / p.name, p, False)
    except OutputPathError:
        raise
    except OSError as exc:
        raise _write_error(paths[0], exc) from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def check_output_folder(target: str | os.PathLike[str], signature: tuple[str, ...]) -> Path:
    """Refuse an output folder that exists, is not empty and does not look like an earlier output.

    A folder output is replaced as a whole; this guards against ``--out .``
    or ``--out ~`` deleting unrelated files.  ``signature`` names files an
    earlier output holds (one of them is enough).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "notes.txt").write_text("mine")
    >>> check_output_folder(d, ("params.yaml",))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lego_slam.core.errors.OutputPathError: ...: folder exists and is not an earlier output (no params.yaml); ...
    """
    p = check_target(target, directory=True)
    if p.is_dir() and any(p.iterdir()) and not any((p / name).exists() for name in signature):
        raise OutputPathError(
            f"{p}: folder exists and is not an earlier output (no {' or '.join(signature)}); "
            "it would be replaced as a whole, choose a new output folder"
        )
    return p


def write_text(target: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``target`` atomically and return the path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)
