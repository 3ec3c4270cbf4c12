"""Where the kit's bundled data lives.

The bundled data (simulated bags, worlds, calibration images) sits in the
``data/`` folder at the top of the checkout.  Code, notebooks and tests find
it through :func:`path`, never through the current working directory.  Set
``LEGO_SLAM_DATA`` to use another folder.

The real reference data the kit does *not* ship (the ACES and Intel logs,
the ROS 1 demo bag, OpenCV's photos) is looked for in ``../shared/data``
beside the checkout, or in ``LEGO_SLAM_SHARED_DATA``: :func:`shared_root`.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import LegoSlamError

_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # lego_slam/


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


def shared_root() -> Path:
    """Folder of the real reference data (``<checkout>/../shared/data``, or ``$LEGO_SLAM_SHARED_DATA``).

    The folder need not exist: callers check the items they need and say what is missing.

    Examples
    --------
    >>> shared_root().name == "data" or "LEGO_SLAM_SHARED_DATA" in os.environ
    True
    """
    env = os.environ.get("LEGO_SLAM_SHARED_DATA")
    if env:
        return Path(env).expanduser().resolve()
    return _PACKAGE_DIR.parent.parent / "shared" / "data"
