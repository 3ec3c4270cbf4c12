"""``lego-slam ros icp|map|aruco|play``: the live ROS 2 nodes (optional extra: rclpy).

Each subcommand starts one node of :mod:`lego_slam.ros2` and spins it until
Ctrl-C (``play`` plays the recording and returns).  Node parameters are
given ROS style, ``-p name:=value``; ``--list`` prints them with their
defaults.  rclpy is imported only when a node starts; without it the
command fails with one line telling how to install the extra.
"""

from __future__ import annotations

import argparse

from ..ros2.entry import NODES, node_defaults, parse_param, run_node
from ._checks import float_in, int_in, positive_float_up_to

COMMAND = "ros"
HELP = "run a live ROS 2 node (icp, map, aruco) or play a recording onto ROS topics (play)"
INPUTS = ("bag",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="ros_node", metavar="NODE", required=True)
    for kind, (_, _, what) in NODES.items():
        p = sub.add_parser(kind, help=what, description=what)
        if kind == "play":
            p.add_argument("bag", help="recording: ROS 2 bag folder (mcap/sqlite3) or ROS 1 .bag")
            p.add_argument(
                "--rate", type=float_in(0.0, 1e6), help="speed factor (default 1; 0: as fast as possible)"
            )
            p.add_argument(
                "--start", type=float_in(0.0, 1e9), help="start this many seconds into the recording"
            )
            p.add_argument("--duration", type=positive_float_up_to(1e9), help="play only this many seconds")
        p.add_argument(
            "-p",
            "--param",
            action="append",
            default=[],
            metavar="NAME:=VALUE",
            help="node parameter (repeatable)",
        )
        p.add_argument("--domain-id", type=int_in(0, 232), help="ROS_DOMAIN_ID for this node")
        p.add_argument(
            "--localhost",
            action="store_true",
            help="keep DDS traffic on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE)",
        )
        p.add_argument(
            "--list", action="store_true", help="list the node's parameters and defaults, then exit"
        )


def run(args: argparse.Namespace) -> int:
    kind = args.ros_node
    defaults = node_defaults(kind)
    if args.list:
        for k, v in defaults.items():
            print(f"{k}: {v!r}")
        return 0
    params = dict(parse_param(p, defaults) for p in args.param)
    if kind == "play":
        params["bag"] = args.bag
        for k in ("rate", "start", "duration"):
            if getattr(args, k) is not None:
                params[k] = float(getattr(args, k))
    return run_node(kind, params, domain_id=args.domain_id, localhost=args.localhost)
