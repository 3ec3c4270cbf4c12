"""rclpy availability, a loopback-only ROS environment, and spinning nodes in a background thread.

``rclpy`` is optional: :func:`require_rclpy` raises :class:`ROSUnavailableError`
(a :class:`~lego_slam.errors.LegoSlamError`, so the CLI prints one line) with
the ways to get it.

Examples
--------
>>> env = loopback_env(domain_id=7)
>>> env["ROS_AUTOMATIC_DISCOVERY_RANGE"], env["ROS_DOMAIN_ID"]
('LOCALHOST', '7')
>>> 0 <= domain_id_for(123456) <= 101
True
"""

from __future__ import annotations

import os

from ..errors import LegoSlamError

__all__ = [
    "INSTALL_HINT",
    "ROSUnavailableError",
    "rclpy_available",
    "require_rclpy",
    "loopback_env",
    "domain_id_for",
]

INSTALL_HINT = (
    "install the ROS 2 extra: ./kit setup with LEGO_SLAM_ROS=1 or pip install -e .[ros], "
    "or source /opt/ros/jazzy"
)


class ROSUnavailableError(LegoSlamError, ImportError):
    """rclpy (or a ROS message package) cannot be imported."""


def rclpy_available() -> bool:
    """True when ``rclpy`` and the message packages the nodes use import."""
    try:
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


def require_rclpy(what: str = "the ROS 2 nodes") -> None:
    """Raise :class:`ROSUnavailableError` naming ``what`` unless rclpy imports."""
    if not rclpy_available():
        raise ROSUnavailableError(f"{what}: rclpy is not importable; {INSTALL_HINT}")


def domain_id_for(seed: int) -> int:
    """A ROS domain id in 1..101 from ``seed`` (e.g. a process id), for isolated test runs."""
    return 1 + int(seed) % 101


def loopback_env(domain_id: int | None = None, base: dict | None = None) -> dict:
    """A copy of ``base`` (default ``os.environ``) that keeps DDS traffic on this machine.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and, when given,
    ``ROS_DOMAIN_ID``.  Apply it *before* ``rclpy.init``.
    """
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy, conflicts with the range above
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    return env
