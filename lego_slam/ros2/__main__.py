"""``python -m lego_slam.ros2 NODE [-p name:=value ...]``: the same as ``lego-slam ros NODE``."""

from __future__ import annotations

import sys

if __name__ == "__main__":
    from lego_slam.cli import main

    sys.exit(main(["ros", *sys.argv[1:]]))
