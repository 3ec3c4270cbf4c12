"""Running the nodes from a shell: ``lego-slam ros NODE`` and ``python -m lego_slam.ros2 NODE``.

Parameters are given as ``-p name:=value`` (ROS style; the value is parsed
as YAML and coerced to the type of the node's default, so ``-p rate:=2``
works for a float parameter).

Examples
--------
>>> parse_param("rate:=2", {"rate": 1.0})
('rate', 2.0)
>>> parse_param("topics:=[/scan, /odom]", {"topics": [""]})
('topics', ['/scan', '/odom'])
"""

from __future__ import annotations

import importlib
import os
import signal

import yaml

from ..core.errors import LegoSlamError

__all__ = ["NODES", "node_class", "node_defaults", "parse_param", "run_node"]

# command → (module, class, what it does)
NODES = {
    "icp": (
        "icp_node",
        "IcpOdometryNode",
        "lidar odometry: /scan (+ /odom prior) -> /odom_icp, /odom_icp/path",
    ),
    "map": ("grid_node", "GridMapperNode", "occupancy grid: /scan + poses (/odom_icp) -> /map (latched)"),
    "aruco": (
        "aruco_node",
        "ArucoSlamNode",
        "ArUco marker SLAM: camera images -> /aruco/markers, /aruco/pose",
    ),
    "play": ("bag_player", "BagPlayer", "play a recording onto its topics with its original timing"),
}


def node_class(kind: str):
    """The node class of command ``kind`` (imports its module)."""
    if kind not in NODES:
        raise LegoSlamError(f"unknown node {kind!r}: use one of {sorted(NODES)}")
    mod, cls, _ = NODES[kind]
    return getattr(importlib.import_module(f"lego_slam.ros2.{mod}"), cls)


def node_defaults(kind: str) -> dict:
    """Every parameter of node ``kind`` with its default (no ROS needed)."""
    mod = importlib.import_module(f"lego_slam.ros2.{NODES[kind][0]}")
    out = {}
    for name in ("NODE_DEFAULTS", "PLAYER_DEFAULTS", "GRID_DEFAULTS", "ARUCO_DEFAULTS"):
        out.update(getattr(mod, name, {}))
    if kind == "icp":
        from ..icp.odometry import LidarOdometryConfig  # scipy: slow to import
        from .params import odometry_defaults  # scipy: slow to import

        out.update(odometry_defaults(LidarOdometryConfig()))
    return out


def parse_param(text: str, defaults: dict) -> tuple[str, object]:
    """``"name:=value"`` → ``(name, value)`` typed like ``defaults[name]``; raises LegoSlamError."""
    name, sep, raw = text.partition(":=")
    if not sep:
        name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise LegoSlamError(f"parameter {text!r}: write it as name:=value")
    if name not in defaults:
        raise LegoSlamError(f"unknown parameter {name!r}; known: {', '.join(sorted(defaults))}")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise LegoSlamError(f"parameter {name}: cannot parse {raw!r}: {exc}") from None
    d = defaults[name]
    try:
        if isinstance(d, bool):
            value = bool(value)
        elif isinstance(d, float):
            value = float(value)
        elif isinstance(d, int):
            value = int(value)
        elif isinstance(d, str):
            value = "" if value is None else str(value)
        elif isinstance(d, (list, tuple)):
            value = value if isinstance(value, list) else [value]
            value = [type(d[0])(v) for v in value] if d else value
    except (TypeError, ValueError):
        raise LegoSlamError(f"parameter {name}: {raw!r} is not a {type(d).__name__}") from None
    return name, value


def run_node(kind: str, params: dict, *, domain_id: int | None = None, localhost: bool = False) -> int:
    """Create node ``kind`` with ``params`` and spin it until Ctrl-C (the player plays, then returns)."""
    # optional ROS 2 extra: the runtime imports rclpy when it is there (``lego-slam --help`` must not)
    from .runtime import loopback_env, require_rclpy

    require_rclpy(f"lego-slam ros {kind}")
    if localhost or domain_id is not None:
        os.environ.update(loopback_env(domain_id) if localhost else {"ROS_DOMAIN_ID": str(domain_id)})
    import rclpy  # optional ROS 2 extra
    from rclpy.executors import ExternalShutdownException  # optional ROS 2 extra
    from rclpy.parameter import Parameter  # optional ROS 2 extra

    rclpy.init(args=[])  # the parameters come as overrides, never from sys.argv
    node = None
    try:
        cls = node_class(kind)
        node = cls(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        if kind == "play":
            counts = node.play()
            node.get_logger().info(f"played {sum(counts.values())} messages on {len(counts)} topics")
        else:
            signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
