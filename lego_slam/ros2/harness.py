"""Run nodes in this process on a private, loopback-only ROS domain (tests, benchmark, notebook).

:class:`LiveSession` sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
``ROS_DOMAIN_ID`` (default: one reserved for this session, see
:class:`~lego_slam.ros2.runtime.DomainReservation`, so concurrent test runs on
the machine never share a domain) *before* initialising its own rclpy
context, spins every node it creates with a ``SingleThreadedExecutor`` in a
background thread (rclpy's ``MultiThreadedExecutor`` keeps its thread busy
re-checking work already handed to its pool: that thread then holds the GIL
most of the time and starves every other thread of the process; the nodes do
their heavy work in threads of their own instead), and on exit shuts the executor and its worker threads
down, destroys the nodes and the context, releases the domain and restores
the environment — also when the block raised.

Example (as in ``tests/test_ros2_icp.py``)::

    with LiveSession() as s:
        icp = s.node(IcpOdometryNode, scan_qos="reliable")
        odom = s.collect("/odom_icp", Odometry)
        s.node(BagPlayer, spin=False, bag=path, rate=5.0).play()
        s.wait_for(lambda: len(odom) >= 100, timeout=10)
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable

from .runtime import DomainReservation, loopback_env, require_rclpy

__all__ = ["LiveSession"]


class LiveSession:
    """A private rclpy context with an executor thread (a context manager).

    Parameters
    ----------
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` (default: a reserved one, released on exit).
    num_threads : int
        1 (default): a ``SingleThreadedExecutor``; more: a ``MultiThreadedExecutor`` with that many threads.
    """

    def __init__(self, domain_id: int | None = None, num_threads: int = 1) -> None:
        require_rclpy("a live ROS session")
        self._reservation = DomainReservation() if domain_id is None else None
        self.domain_id = self._reservation.domain_id if domain_id is None else int(domain_id)
        self.num_threads = num_threads
        self.nodes: list = []
        self.context = None
        self.executor = None
        self._thread: threading.Thread | None = None
        self._n = 0
        self._saved_env: dict = {}

    def __enter__(self) -> LiveSession:
        import rclpy  # optional ROS 2 extra
        from rclpy.context import Context  # optional ROS 2 extra
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor  # optional ROS 2 extra

        keys = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOCALHOST_ONLY")
        self._saved_env = {k: os.environ.get(k) for k in keys}
        env = loopback_env(self.domain_id)
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        os.environ.update({k: env[k] for k in keys[:2]})  # read by rclpy.init below
        try:
            self.context = Context()
            rclpy.init(args=[], context=self.context)  # never the test runner's sys.argv
            if self.num_threads > 1:
                self.executor = MultiThreadedExecutor(num_threads=self.num_threads, context=self.context)
            else:
                self.executor = SingleThreadedExecutor(context=self.context)
            self._thread = threading.Thread(target=self._spin, daemon=True)
            self._thread.start()
        except BaseException:  # no __exit__ follows a failed __enter__: give back what was taken
            with contextlib.suppress(Exception):  # ... without hiding why it failed
                self.__exit__(None, None, None)
            raise
        return self

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException  # optional ROS 2 extra

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def node(self, cls, name: str | None = None, spin: bool = True, **params):
        """Create ``cls(name, context=..., parameter_overrides=params)``; spun unless ``spin=False``."""
        from rclpy.parameter import Parameter  # optional ROS 2 extra

        kwargs = {
            "context": self.context,
            "parameter_overrides": [Parameter(k, value=v) for k, v in params.items()],
        }
        node = cls(name, **kwargs) if name else cls(**kwargs)
        self.nodes.append(node)
        if spin:
            self.executor.add_node(node)
        return node

    def collect(self, topic: str, msg_type, qos=None, convert: Callable | None = None) -> list:
        """Subscribe ``topic`` from a fresh node; returns the list the messages (or ``convert(msg)``) land in."""
        from rclpy.node import Node  # optional ROS 2 extra

        from .qos import qos_profile  # optional ROS 2 extra

        self._n += 1
        node = Node(f"collector_{self._n}", context=self.context)
        out: list = []
        node.create_subscription(
            msg_type,
            topic,
            lambda m: out.append(convert(m) if convert else m),
            qos or qos_profile("reliable", 5000),
        )
        self.nodes.append(node)
        self.executor.add_node(node)
        return out

    @staticmethod
    def wait_for(condition: Callable[[], bool], timeout: float, period: float = 0.02) -> bool:
        """Poll ``condition`` until it holds or ``timeout`` seconds pass; returns its last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(period)
        return bool(condition())

    def __exit__(self, *exc) -> None:
        import rclpy  # optional ROS 2 extra

        try:
            if self.executor is not None:
                self.executor.shutdown(timeout_sec=5.0)
            if self._thread is not None:
                self._thread.join(timeout=5.0)
        finally:
            for n in self.nodes:
                try:
                    n.destroy_node()
                except Exception:  # a node already torn down must not hide the test's own error
                    pass
            pool = getattr(self.executor, "_executor", None)  # MultiThreadedExecutor's thread pool
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
            if self.context is not None:
                rclpy.try_shutdown(context=self.context)
                self.context.destroy()
            if self._reservation is not None:
                self._reservation.release()
            for k, v in self._saved_env.items():  # the process environment as it was
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
