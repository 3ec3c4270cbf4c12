"""rclpy availability, a loopback-only ROS environment, and spinning nodes in a background thread.

``rclpy`` is optional: :func:`require_rclpy` raises :class:`ROSUnavailableError`
(a :class:`~lego_slam.core.errors.LegoSlamError`, so the CLI prints one line) with
the ways to get it.

Examples
--------
>>> env = loopback_env(domain_id=7)
>>> env["ROS_AUTOMATIC_DISCOVERY_RANGE"], env["ROS_DOMAIN_ID"]
('LOCALHOST', '7')
>>> 0 <= domain_id_for(123456) <= 101
True
>>> with DomainReservation() as d:   # a domain no other kit process on this machine holds
...     1 <= d.domain_id <= 101
True
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..core.errors import LegoSlamError

try:  # the base class of the kit's nodes; without rclpy the modules still import (require_rclpy raises)
    from rclpy.node import Node
except ImportError:
    Node = object

__all__ = [
    "Node",
    "INSTALL_HINT",
    "ROSUnavailableError",
    "rclpy_available",
    "require_rclpy",
    "loopback_env",
    "domain_id_for",
    "DomainReservation",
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
        import geometry_msgs.msg  # optional ROS 2 extra (probe)  # noqa: F401
        import nav_msgs.msg  # optional ROS 2 extra (probe)  # noqa: F401
        import rclpy  # optional ROS 2 extra (probe)  # noqa: F401
        import sensor_msgs.msg  # optional ROS 2 extra (probe)  # noqa: F401
        import visualization_msgs.msg  # optional ROS 2 extra (probe)  # noqa: F401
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


class DomainReservation:
    """A ROS domain id held by this process alone among the kit's processes on this machine.

    Loopback-only discovery still connects every process of the machine on
    the same ``ROS_DOMAIN_ID``: two people running the live tests at once on
    domain ids drawn from their process ids would see each other's topics.
    Each id 1..101 has a lock file in the temporary directory; the first id
    (from ``seed``, default the process id, on) whose lock this process gets
    (``fcntl.flock``, released on :meth:`release` or when the process dies,
    also when killed) is the reservation.  A context manager.

    Raises
    ------
    LegoSlamError
        When all 101 ids are held.
    """

    def __init__(self, seed: int | None = None) -> None:
        import fcntl  # POSIX only

        start = domain_id_for(os.getpid() if seed is None else seed) - 1
        folder = Path(tempfile.gettempdir())
        self._fd: int | None = None
        for k in range(101):
            domain = 1 + (start + k) % 101
            fd = _open_lock(folder / f"lego-slam-ros-domain-{domain}.lock")
            if fd is None:  # another user's lock file we may not open: try the next id
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self._fd, self.domain_id = fd, domain
            return
        raise LegoSlamError(f"every ROS domain id 1..101 is held by another lego-slam process ({folder})")

    def release(self) -> None:
        """Give the id back (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DomainReservation:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _open_lock(path: Path) -> int | None:
    """A read-only descriptor of the lock file (created if missing; ``flock`` needs no write access).

    None when it cannot be opened (another user's file that this one may not read, or
    ``fs.protected_regular`` refusing ``O_CREAT`` on another user's file in /tmp).
    """
    for flags in (os.O_RDONLY | os.O_CREAT, os.O_RDONLY):
        try:
            return os.open(path, flags, 0o666)
        except OSError:
            continue
    return None
