"""Where ``lego-slam markers`` takes the markers' dictionary and side length from when the command line is silent.

In order: ``--dictionary`` / ``--size``; else the ``markers:`` section of a
world file (``--world FILE``, or the world the recording's ``truth.yaml`` names:
the simulator writes one beside every bag); else, for the dictionary only,
:func:`lego_slam.aruco.choose.detect_dictionary` on a few frames.  A size
nobody gives is refused: poses scale with it, and no image can tell a 12 cm
marker at 1 m from a 6 cm one at 0.5 m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from ..core import data
from ..core.errors import ConfigError
from ..sim.world import load_world
from ._checks import read_input

__all__ = ["MarkerSetup", "recorded_world", "world_markers"]


@dataclass(frozen=True)
class MarkerSetup:
    """A dictionary and a marker side (either may be None: not known) and where they came from."""

    dictionary: str | None = None
    size: float | None = None
    source: str = ""


def world_markers(path: str | Path, source: str | None = None) -> MarkerSetup:
    """The dictionary and side of the markers of a world file.

    Raises
    ------
    ConfigError
        The world has no markers, or markers of several sizes or
        dictionaries (then ``--size`` and ``--dictionary`` must say).
    """
    world = read_input(load_world, path, "a world file")
    where = source or str(path)
    if not world.markers:
        raise ConfigError(f"{where}: the world has no markers; give --size and --dictionary")
    sizes = sorted({float(m.size) for m in world.markers})
    names = sorted({m.dictionary for m in world.markers})
    if len(sizes) > 1 or len(names) > 1:
        raise ConfigError(
            f"{where}: the world's markers are of several sizes or dictionaries "
            f"({', '.join(f'{s:g} m' for s in sizes)}; {', '.join(names)}); give --size and --dictionary"
        )
    return MarkerSetup(names[0], sizes[0], where)


def recorded_world(recording_path: str | Path) -> Path | None:
    """The world file named by the ``truth.yaml`` beside a recording, or None.

    The name is looked for beside the recording, one folder up, then among
    the kit's bundled worlds (``data/worlds``).
    """
    p = Path(recording_path)
    folder = p if p.is_dir() else p.parent
    truth = folder / "truth.yaml"
    if not truth.is_file():
        return None
    try:
        name = (yaml.safe_load(truth.read_text()) or {}).get("world")
    except (yaml.YAMLError, UnicodeDecodeError, AttributeError, OSError):
        return None  # not the simulator's truth file: it says nothing about markers
    if not isinstance(name, str) or not name.strip():
        return None
    name = Path(name.strip()).name
    if not name.endswith((".yaml", ".yml")):
        name += ".yaml"
    for candidate in (folder / name, folder.parent / name, data.path(f"worlds/{name}", must_exist=False)):
        if candidate.is_file():
            return candidate
    return None
