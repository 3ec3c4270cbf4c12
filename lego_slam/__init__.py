"""lego-slam: localisation and mapping on a LEGO EV3 robot, as a teaching kit.

Importing the package is cheap: submodules (``lego_slam.io``,
``lego_slam.icp``, ...) are imported on first attribute access, and heavy
optional libraries (open3d, ipywidgets, OpenCV) only inside the functions
that need them.
"""

from __future__ import annotations

import importlib
from typing import Any

from .core.errors import (
    CalibrationError,
    LegoSlamError,
    MapError,
    MarkerError,
    PoseGraphError,
    RecordingError,
    RegistrationError,
    TrajectoryError,
    WorldError,
)

__version__ = "0.1.0"

__all__ = [
    "CalibrationError",
    "LegoSlamError",
    "MapError",
    "MarkerError",
    "PoseGraphError",
    "RecordingError",
    "RegistrationError",
    "TrajectoryError",
    "WorldError",
    "__version__",
]


def __getattr__(name: str) -> Any:
    """Import submodules lazily so that ``import lego_slam`` stays fast."""
    if name.startswith("_"):
        raise AttributeError(name)
    try:
        module = importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name == f"{__name__}.{name}":
            raise AttributeError(f"module 'lego_slam' has no attribute {name!r}") from None
        raise
    globals()[name] = module
    return module
