"""A TCP relay between the laptop and the brick that can freeze, to rehearse a Wi-Fi drop.

``LinkProxy(target_port)`` listens on ``127.0.0.1:proxy.port`` and relays
every connection to ``127.0.0.1:target_port``.  ``freeze()`` stops relaying in
both directions while keeping the sockets open (what a lost Wi-Fi link looks
like to both ends: silence, no reset); ``thaw()`` relays new connections again; the
frozen ones stay open but dead (neither end ever hears a reset, as after a
real radio drop) until :meth:`LinkProxy.stop`.
Used by the robustness tests; handy to try the driver's behaviour by hand.
"""

from __future__ import annotations

import logging
import select
import socket
import threading

LOG = logging.getLogger("lego_slam.ev3.linkproxy")


class LinkProxy:
    """Relay ``127.0.0.1:port`` → ``127.0.0.1:target_port`` in a thread (context manager)."""

    def __init__(self, target_port: int, host: str = "127.0.0.1") -> None:
        self.target = (host, int(target_port))
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, 0))
        self.listener.listen(4)
        self.port = self.listener.getsockname()[1]
        self.frozen = threading.Event()
        self._stop = threading.Event()
        self._pairs: list[tuple[socket.socket, socket.socket]] = []
        self._dead: list[tuple[socket.socket, socket.socket]] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="link-proxy", daemon=True)

    def start(self) -> LinkProxy:
        self._thread.start()
        return self

    def freeze(self) -> None:
        """Stop relaying (both directions), keep the connections open."""
        self.frozen.set()

    def thaw(self) -> None:
        """Relay new connections again; the frozen ones stay open and silent."""
        with self._lock:
            self._dead += self._pairs
            self._pairs = []
        self.frozen.clear()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                socks = [s for pair in self._pairs for s in pair]
            rlist = [self.listener] + ([] if self.frozen.is_set() else socks)
            try:
                ready, _, _ = select.select(rlist, [], [], 0.02)
            except (OSError, ValueError):
                continue
            if self.listener in ready and not self.frozen.is_set():
                a, _ = self.listener.accept()
                try:
                    b = socket.create_connection(self.target, timeout=1.0)
                except OSError as exc:
                    LOG.warning("proxy cannot reach %s:%d (%s)", *self.target, exc)
                    a.close()
                    continue
                with self._lock:
                    self._pairs.append((a, b))
            for s in ready:
                if s is self.listener:
                    continue
                with self._lock:
                    pair = next((p for p in self._pairs if s in p), None)
                if pair is None:
                    continue
                other = pair[1] if s is pair[0] else pair[0]
                try:
                    data = s.recv(65536)
                    if data:
                        other.sendall(data)
                except OSError:
                    data = b""
                if not data:
                    with self._lock:
                        if pair in self._pairs:
                            self._pairs.remove(pair)
                    pair[0].close()
                    pair[1].close()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.thaw()
        for a, b in self._dead:
            a.close()
            b.close()
        self.listener.close()

    def __enter__(self) -> LinkProxy:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
