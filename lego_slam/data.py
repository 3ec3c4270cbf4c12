"""Where the kit's bundled data lives.

The bundled data (simulated bags, worlds, calibration images) sits in the
``data/`` folder at the top of the checkout.  Code, notebooks and tests find
it through :func:`path`, never through the current working directory.  Set
``LEGO_SLAM_DATA`` to use another folder.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import LegoSlamError

_PACKAGE_DIR = Path(__file__).resolve().parent


def root() -> Path:
    """Folder holding the bundled data (``<checkout>/data`` by default)."""
    env = os.environ.get("LEGO_SLAM_DATA")
    if env:
        return Path(env).expanduser().resolve()
    return _PACKAGE_DIR.parent / "data"


def path(relative: str | os.PathLike[str] = "", *, must_exist: bool = True) -> Path:
    """Absolute path of a bundled data item.

    Parameters
    ----------
    relative : str or PathLike
        Path below the data folder, e.g. ``"bags/room_loop"``.
    must_exist : bool
        Raise :class:`LegoSlamError` when the item does not exist.

    Examples
    --------
    >>> path("worlds", must_exist=False).name
    'worlds'
    """
    p = root() / Path(relative)
    if must_exist and not p.exists():
        raise LegoSlamError(
            f"bundled data item {str(relative)!r} not found at {p}; regenerate it with "
            "'lego-slam simulate' (see data/README.md) or set LEGO_SLAM_DATA"
        )
    return p
