"""Atomic output files: write to a temporary sibling, then rename over the target.

A reader never sees a half-written file, and an error half-way leaves any
previous file untouched.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import OutputPathError

__all__ = ["OutputPathError", "atomic_path", "check_target", "write_text"]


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
    target.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    tmp = tmpdir / target.name
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"nothing was written to {tmp} for {target}")
        if directory and target.exists():
            backup = target.with_name(f".{target.name}.old")
            shutil.rmtree(backup, ignore_errors=True)
            os.replace(target, backup)
            os.replace(tmp, target)
            shutil.rmtree(backup, ignore_errors=True)
        else:
            try:
                os.replace(tmp, target)
            except (IsADirectoryError, NotADirectoryError):  # appeared while writing
                check_target(target, directory=directory)
                raise
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def write_text(target: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``target`` atomically and return the path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)
