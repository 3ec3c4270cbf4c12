"""ROS parameters from the library's dataclass defaults, and back.

Every node declares its parameters with the library's defaults
(:class:`~lego_slam.icp.odometry.LidarOdometryConfig`, ...), so ``ros2 param
list`` shows the same numbers as ``lego-slam icp --save-config``; the nodes
(``icp_odometry``, ``grid_mapper``, ``aruco_slam``, ``bag_player``,
``lego_driver``) all read theirs with :func:`declared`.

Examples
--------
>>> from lego_slam.icp.odometry import LidarOdometryConfig
>>> flat = odometry_defaults(LidarOdometryConfig())
>>> flat["mode"], flat["method"], flat["voxel"] == LidarOdometryConfig().voxel
('scan2map', 'p2l', True)
>>> odometry_config(dict(flat, method="p2p")).icp.method
'p2p'
"""

from __future__ import annotations

from dataclasses import fields, replace

from ..icp.config import ICPConfig
from ..icp.odometry import LidarOdometryConfig

__all__ = ["ICP_KEYS", "odometry_defaults", "odometry_config", "declare", "values", "declared"]

# ICPConfig fields exposed as node parameters (the rest keep their defaults)
ICP_KEYS = (
    "method",
    "correspondence",
    "max_distance",
    "max_iterations",
    "normal_k",
    "robust",
    "robust_scale",
)


def odometry_defaults(cfg: LidarOdometryConfig) -> dict:
    """Flat parameter dict: the scalar fields of ``cfg`` and :data:`ICP_KEYS` of ``cfg.icp``.

    Fields whose default is None (e.g. ``prior_sigma``) are left out: a ROS
    parameter needs a typed default, and the node then keeps the library's.
    """
    out = {
        f.name: getattr(cfg, f.name)
        for f in fields(cfg)
        if f.name != "icp" and getattr(cfg, f.name) is not None
    }
    out.update({k: getattr(cfg.icp, k) for k in ICP_KEYS})
    return out


def odometry_config(flat: dict, base: LidarOdometryConfig | None = None) -> LidarOdometryConfig:
    """An :class:`LidarOdometryConfig` from a flat parameter dict (unknown keys ignored; validated)."""
    base = base or LidarOdometryConfig()
    own = {f.name for f in fields(base)} - {"icp"}
    icp_changes = {k: flat[k] for k in ICP_KEYS if k in flat}
    icp: ICPConfig = base.icp.with_(**icp_changes)
    # ROS array parameters come back as lists: tuple-valued fields (prior_sigma) get tuples again
    mine = {k: tuple(v) if isinstance(getattr(base, k), tuple) else v for k, v in flat.items() if k in own}
    return replace(base, icp=icp, **mine)


def declare(node, defaults: dict) -> None:
    """Declare every ``name: default`` as a ROS parameter of ``node`` (types from the defaults)."""
    for name, value in defaults.items():
        if isinstance(value, tuple):
            value = list(value)
        node.declare_parameter(name, value)


def values(node, names) -> dict:
    """Current values of parameters ``names`` of ``node``."""
    return {n: node.get_parameter(n).value for n in names}


def declared(node, defaults: dict) -> dict:
    """Declare ``defaults`` as ROS parameters of ``node`` (:func:`declare`); returns their current values.

    The values are the defaults overridden by ``parameter_overrides``,
    ``--ros-args -p`` or a launch file, as the node sees them.
    """
    declare(node, defaults)
    return values(node, defaults)
