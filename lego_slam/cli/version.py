"""``lego-slam version``: the kit's version and the versions of the libraries it uses."""

from __future__ import annotations

import argparse
import importlib.metadata as md

from .. import __version__

COMMAND = "version"
HELP = "print the kit's version and the versions of the libraries it relies on"

_LIBS = [
    "numpy",
    "scipy",
    "matplotlib",
    "opencv-contrib-python-headless",
    "open3d",
    "rosbags",
    "pyyaml",
    "tqdm",
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print(f"lego-slam {__version__}")
    for name in _LIBS:
        try:
            print(f"  {name} {md.version(name)}")
        except md.PackageNotFoundError:
            print(f"  {name} (not installed)")
    return 0
