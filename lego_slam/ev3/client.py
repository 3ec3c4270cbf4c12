"""The laptop side of the EV3 link: a threaded client that connects, streams commands, reconnects.

:class:`EV3Client` owns one background thread.  It connects to the brick,
does the HELLO/WELCOME handshake, then

* sends a CMD every ``1/cmd_rate`` s (the keepalive that feeds the brick's
  watchdog): the target twist, clipped to :class:`Limits` and to the
  brick's ``max_wheel_speed``, ramped with the acceleration limits, turned
  into wheel speeds with the brick's nominal geometry;
* puts every STATE into a bounded queue that the consumer drains with
  :meth:`EV3Client.states` (the network thread never runs user code, so a
  slow consumer cannot delay the commands; when the queue overflows the
  oldest states are dropped and logged: the encoders are absolute, odometry
  loses samples, not position);
* declares the link lost when the brick has been silent for
  ``silence_timeout`` s (or on EOF, an ERROR, garbage), logs it, resets the
  command to zero and reconnects every ``reconnect_delay`` s.  A protocol
  version mismatch or a refused token is not retried (:attr:`EV3Client.fatal`);
* zeroes the command when :meth:`EV3Client.set_twist` has not been called
  for ``command_timeout`` s (the ``/cmd_vel`` watchdog: a hung teleop or
  planner stops the robot, the brick's own watchdog only sees the link);
* drops (and logs) a well-framed frame whose payload does not decode, and
  goes on; any other error ends the connection (the brick stops) and the
  thread calls again: it never dies of a bad frame.

The handshake answers the brick's CHALLENGE with ``HMAC-SHA256(token,
nonce)`` (:mod:`.auth`); the token comes from the ``token`` argument or the
token file (:func:`load_token`).

Twist: ``v`` m/s forward, ``w`` rad/s counter-clockwise, in ``base_link``.
"""

from __future__ import annotations

import atexit
import collections
import logging
import math
import os
import select
import socket
import threading
import time
from dataclasses import dataclass, fields

from ..core.errors import ConfigError
from . import auth
from . import protocol as P

LOG = logging.getLogger("lego_slam.ev3.client")


@dataclass(frozen=True)
class Limits:
    """Speed and acceleration limits applied to every command (m/s, rad/s, m/s², rad/s²)."""

    max_speed: float = 0.3
    max_turn_rate: float = 2.0
    accel: float = 0.5
    turn_accel: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            check_positive(f.name, getattr(self, f.name))


def check_positive(name: str, value: float) -> float:
    """``float(value)`` if it is a positive finite number; else :class:`ConfigError` naming ``name``.

    Examples
    --------
    >>> check_positive("max_speed", 0.3)
    0.3
    >>> Limits(max_speed=-0.3)
    Traceback (most recent call last):
    ...
    lego_slam.core.errors.ConfigError: max_speed must be a positive finite number, got -0.3
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}")
    return v


def load_token(path: str | os.PathLike[str] | None = None, wait: float = 0.0) -> bytes:
    """The shared token from ``path`` (None: :func:`auth.default_token_path`); ConfigError naming the file.

    ``wait``: seconds to wait for a missing file to appear (a simulated brick started at
    the same moment, as by the launch file's ``sim:=true``, creates it within a second).
    """
    where = os.fspath(path) if path is not None else auth.default_token_path()
    deadline = time.monotonic() + wait
    while not os.path.exists(where) and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        return auth.read_token(where)
    except auth.TokenError as exc:
        raise ConfigError(str(exc)) from None


@dataclass(frozen=True)
class BrickState:
    """One STATE frame as received.

    Attributes
    ----------
    seq : int
    t_brick : float
        Brick clock, seconds.
    received : float
        Laptop wall clock (``time.time()``) at reception, seconds.
    ticks : (2,) int
        Left/right encoder positions, ticks.
    speeds : (2,) float
        Left/right wheel speeds, ticks/s.
    gyro_angle, gyro_rate : int
        Degrees and deg/s, **clockwise** positive (EV3 sign).
    flags : int
        ``protocol.FLAG_*``.
    connection : int
        Number of the connection it came on (1, 2, ... after reconnects).
    """

    seq: int
    t_brick: float
    received: float
    ticks: tuple[int, int]
    speeds: tuple[float, float]
    gyro_angle: int
    gyro_rate: int
    flags: int
    connection: int


class LinkLost(Exception):
    """The current connection is unusable (reason in the message)."""


def ramp(current: float, target: float, limit: float) -> float:
    """Move ``current`` towards ``target`` by at most ``limit``.

    Examples
    --------
    >>> ramp(0.0, 1.0, 0.25), ramp(1.0, 0.9, 0.25)
    (0.25, 0.9)
    """
    return current + max(-limit, min(limit, target - current))


def twist_to_wheels(v: float, w: float, geometry: dict) -> tuple[float, float]:
    """Twist (m/s, rad/s) → left/right wheel set-points in ticks/s with the nominal geometry.

    Examples
    --------
    >>> g = {"wheel_radius": 0.028, "track_width": 0.125, "ticks_per_rev": 360}
    >>> [round(x, 3) for x in twist_to_wheels(0.1, 0.0, g)]
    [204.628, 204.628]
    """
    r, b = geometry["wheel_radius"], geometry["track_width"]
    k = geometry["ticks_per_rev"] / (2 * math.pi)
    return (v - w * b / 2) / r * k, (v + w * b / 2) / r * k


class EV3Client:
    """Threaded client of the brick program (or of the simulated brick).

    Parameters
    ----------
    host, port : str, int
    limits : Limits
    token : bytes or None
        The shared token (None: read the token file, :func:`load_token`).
    cmd_rate : float
        CMD frames per second (also the keepalive).
    command_timeout : float
        Seconds without :meth:`set_twist` before the command is zeroed (the ``/cmd_vel`` watchdog).
    silence_timeout : float
        Seconds without any frame from the brick before the link counts as lost.
    connect_timeout, reconnect_delay, ping_interval : float
        Seconds.
    queue_size : int
        STATE frames held for the consumer.
    rcvbuf : int or None
        ``SO_RCVBUF`` of the socket (tests use a small one).
    """

    def __init__(
        self,
        host: str,
        port: int = P.DEFAULT_PORT,
        *,
        limits: Limits | None = None,
        token: bytes | None = None,
        cmd_rate: float = 20.0,
        command_timeout: float = 0.5,
        silence_timeout: float = 0.5,
        connect_timeout: float = 2.0,
        reconnect_delay: float = 0.5,
        ping_interval: float = 1.0,
        queue_size: int = 256,
        rcvbuf: int | None = None,
        name: str = "lego-slam",
    ) -> None:
        self.host, self.port = host, int(port)
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"port must be a TCP port 0..65535, got {port}")
        self.limits = limits or Limits()
        self.token = bytes(token) if token is not None else load_token()
        self.cmd_period = 1.0 / check_positive("cmd_rate", cmd_rate)
        self.command_timeout = check_positive("command_timeout", command_timeout)
        self.silence_timeout = check_positive("silence_timeout", silence_timeout)
        self.connect_timeout = check_positive("connect_timeout", connect_timeout)
        self.reconnect_delay = check_positive("reconnect_delay", reconnect_delay)
        self.ping_interval = check_positive("ping_interval", ping_interval)
        if int(queue_size) < 1:
            raise ConfigError(f"queue_size must be at least 1, got {queue_size}")
        self.rcvbuf = rcvbuf
        self.name = name
        self.geometry: dict | None = None
        self.connections = 0
        self.link_drops = 0
        self.dropped_states = 0
        self.malformed = 0  # frames from the brick whose payload did not decode (dropped)
        self.command_timeouts = 0
        self.fatal: str | None = None
        self.rtt: float | None = None
        self.connected = threading.Event()
        self._target = (0.0, 0.0)
        self._current = (0.0, 0.0)
        self._last_twist = time.monotonic()
        self._lock = threading.Lock()
        self._queue: collections.deque[BrickState] = collections.deque(maxlen=queue_size)
        self._overflowing = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None

    # -- public API --------------------------------------------------------------------
    def start(self) -> EV3Client:
        """Start the network thread; a client still running when the interpreter exits is stopped then."""
        self._thread = threading.Thread(target=self._run, name="ev3-client", daemon=True)
        atexit.register(self._stop_at_exit)  # a program that forgot stop() (or never got there) says BYE
        self._thread.start()
        return self

    def stop(self, timeout: float = 3.0) -> None:
        """Send a zero command and BYE, close, join the thread."""
        atexit.unregister(self._stop_at_exit)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError("EV3 client thread did not stop")

    def _stop_at_exit(self) -> None:
        try:
            self.stop()
        except RuntimeError as exc:
            LOG.error("at exit: %s", exc)

    def __enter__(self) -> EV3Client:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def wait_connected(self, timeout: float) -> bool:
        return self.connected.wait(timeout)

    def set_twist(self, v: float, w: float) -> None:
        """Target twist (m/s, rad/s); clipped to the limits, reached through the ramps."""
        if not (math.isfinite(v) and math.isfinite(w)):
            LOG.warning("ignored a non-finite twist command (%r, %r)", v, w)
            return
        lim = self.limits
        with self._lock:
            self._last_twist = time.monotonic()
            self._target = (
                max(-lim.max_speed, min(lim.max_speed, v)),
                max(-lim.max_turn_rate, min(lim.max_turn_rate, w)),
            )

    @property
    def command(self) -> tuple[float, float]:
        """The twist currently sent (after limits and ramps)."""
        with self._lock:
            return self._current

    def states(self) -> list[BrickState]:
        """Every STATE received since the last call (oldest first)."""
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
            if self._overflowing:
                LOG.info("state consumer caught up (%d STATE frames dropped so far)", self.dropped_states)
                self._overflowing = False
        return out

    # -- the network thread -------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._session()
            except LinkLost as exc:
                self.link_drops += 1
                LOG.warning(
                    "link to the brick %s:%d lost: %s; command reset to zero, reconnecting",
                    self.host, self.port, exc,
                )  # fmt: skip
            except OSError as exc:
                LOG.warning(
                    "cannot reach the brick %s:%d (%s); retrying in %.1f s",
                    self.host, self.port, exc, self.reconnect_delay,
                )  # fmt: skip
            except Exception as exc:  # a bug or a surprise: end this connection safely, call again
                self.link_drops += 1
                LOG.exception(
                    "link to the brick %s:%d failed (%s: %s); motors stopped, reconnecting",
                    self.host, self.port, type(exc).__name__, exc,
                )  # fmt: skip
            finally:
                self.connected.clear()
                with self._lock:
                    self._target = self._current = (0.0, 0.0)
                if self._sock is not None:
                    self._goodbye(self._sock)
                    self._sock.close()
                    self._sock = None
            if self.fatal is not None:
                LOG.error("giving up on the brick %s:%d: %s", self.host, self.port, self.fatal)
                return
            self._stop.wait(self.reconnect_delay)

    @staticmethod
    def _goodbye(sock: socket.socket) -> None:
        """Best effort: a zero command and BYE (the brick stops the motors on either)."""
        try:
            sock.settimeout(0.2)
            sock.sendall(P.encode_cmd(0, 0.0, 0.0) + P.encode_bye())
        except OSError:
            pass

    def _handshake(self, sock: socket.socket, dec: P.FrameDecoder) -> list[P.Frame]:
        sock.sendall(P.encode_hello(self.name))
        deadline = time.monotonic() + self.connect_timeout
        while time.monotonic() < deadline:
            ready, _, _ = select.select([sock], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            data = sock.recv(4096)
            if not data:
                raise LinkLost("brick closed the connection during the handshake")
            frames = dec.feed(data)
            for i, f in enumerate(frames):
                if f.type == P.MSG_ERROR:
                    code, text = P.decode_error(f.payload)
                    if code == P.ERR_VERSION:
                        self.fatal = (
                            f"protocol version mismatch: {text} (copy this kit's brick.py to the brick)"
                        )
                    if code == P.ERR_AUTH:
                        self.fatal = (
                            f"the brick refused this laptop's token ({text}): copy the brick's token "
                            f"file to {auth.default_token_path()} (docs/robot.md)"
                        )
                    raise LinkLost(f"brick refused the connection: {text}")
                if f.type == P.MSG_CHALLENGE:
                    nonce = P.decode_challenge(f.payload)
                    sock.sendall(P.encode_auth(auth.response(self.token, nonce)))
                    continue
                if f.type == P.MSG_WELCOME:
                    if f.version != P.PROTOCOL_VERSION:
                        self.fatal = (
                            f"protocol version mismatch: brick speaks v{f.version}, this laptop "
                            f"v{P.PROTOCOL_VERSION} (copy this kit's brick.py to the brick)"
                        )
                        sock.sendall(P.encode_error(P.ERR_VERSION, self.fatal))
                        raise LinkLost(self.fatal)
                    self.geometry = P.decode_welcome(f.payload)
                    return frames[i + 1 :]
                raise LinkLost(f"expected WELCOME, got {f.name}")
        raise LinkLost(f"no WELCOME within {self.connect_timeout:.1f} s")

    def _session(self) -> None:
        sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
        self._sock = sock
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if self.rcvbuf:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.rcvbuf)
        dec = P.FrameDecoder()
        try:
            early = self._handshake(sock, dec)
        except P.ProtocolError as exc:
            raise LinkLost(f"protocol error in the handshake: {exc}") from None
        self.connections += 1
        conn = self.connections
        g = self.geometry
        LOG.info(
            "connected to brick %r at %s:%d (protocol v%d, %.0f Hz, watchdog %.2f s)",
            g["name"], self.host, self.port, P.PROTOCOL_VERSION, g["state_rate_hz"], g["watchdog_s"],
        )  # fmt: skip
        self.connected.set()
        sock.settimeout(0.5)
        last_rx = time.monotonic()
        next_cmd = next_ping = last_rx
        cmd_seq = ping_seq = 0
        pending = early
        while not self._stop.is_set():
            now = time.monotonic()
            for f in pending:
                self._on_frame(f, conn)
                last_rx = now
            pending = []
            if now - last_rx > self.silence_timeout:
                raise LinkLost(
                    f"brick silent for {now - last_rx:.2f} s (timeout {self.silence_timeout:.2f} s)"
                )
            try:
                if now >= next_cmd:
                    left, right = self._next_wheel_command(g)
                    sock.sendall(P.encode_cmd(cmd_seq, left, right))
                    cmd_seq += 1
                    next_cmd = max(next_cmd + self.cmd_period, now)
                if now >= next_ping:
                    sock.sendall(P.encode_ping(ping_seq, now))
                    ping_seq += 1
                    next_ping = now + self.ping_interval
                ready, _, _ = select.select(
                    [sock], [], [], max(0.0, min(next_cmd, next_ping) - time.monotonic())
                )
                if ready:
                    data = sock.recv(65536)
                    if not data:
                        raise LinkLost("brick closed the connection")
                    pending = dec.feed(data)
            except TimeoutError:
                raise LinkLost("sending to the brick timed out") from None
            except P.ProtocolError as exc:
                raise LinkLost(f"protocol error: {exc}") from None
            except OSError as exc:
                raise LinkLost(self._last_words(sock, dec) or f"connection broken ({exc})") from None
        # orderly end
        try:
            sock.sendall(P.encode_cmd(cmd_seq, 0.0, 0.0) + P.encode_bye())
        except OSError:
            pass

    @staticmethod
    def _last_words(sock: socket.socket, dec: P.FrameDecoder) -> str | None:
        """The reason in a BYE or ERROR still unread when the connection broke (a send can fail first)."""
        try:
            sock.setblocking(False)
            frames = dec.feed(sock.recv(65536))
        except (OSError, P.ProtocolError):
            return None
        for f in frames:
            if f.type == P.MSG_BYE:
                return "brick said BYE (brick program stopped)"
            if f.type == P.MSG_ERROR:
                code, text = P.decode_error(f.payload)
                return f"brick sent ERROR {code}: {text}"
        return None

    def _next_wheel_command(self, g: dict) -> tuple[float, float]:
        lim = self.limits
        with self._lock:
            silent = time.monotonic() - self._last_twist
            if silent > self.command_timeout and self._target != (0.0, 0.0):
                self._target = (0.0, 0.0)
                self.command_timeouts += 1
                LOG.warning(
                    "no new twist command for %.2f s (command_timeout %.2f s): stopping",
                    silent, self.command_timeout,
                )  # fmt: skip
            v, w = self._current
            tv, tw = self._target
            v = ramp(v, tv, lim.accel * self.cmd_period)
            w = ramp(w, tw, lim.turn_accel * self.cmd_period)
            self._current = (v, w)
        left, right = twist_to_wheels(v, w, g)
        peak = max(abs(left), abs(right))
        if peak > g["max_wheel_speed"] > 0:  # the brick would scale them anyway: say so once here
            k = g["max_wheel_speed"] / peak
            left, right = left * k, right * k
        return left, right

    def _on_frame(self, f: P.Frame, conn: int) -> None:
        try:
            self._apply(f, conn)
        except P.ProtocolError as exc:  # a well-framed frame with a bad payload: log, drop, go on
            self.malformed += 1
            if self.malformed <= 3 or self.malformed % 100 == 0:
                LOG.warning(
                    "dropped a malformed %s frame from the brick (%s); %d so far",
                    f.name, exc, self.malformed,
                )  # fmt: skip

    def _apply(self, f: P.Frame, conn: int) -> None:
        if f.type == P.MSG_STATE:
            s = P.decode_state(f.payload)
            st = BrickState(s[0], s[1], time.time(), (s[2], s[3]), (s[4], s[5]), s[6], s[7], s[8], conn)
            with self._lock:
                if len(self._queue) == self._queue.maxlen:
                    self.dropped_states += 1
                    if not self._overflowing:
                        LOG.warning(
                            "state consumer too slow: dropping the oldest STATE frames (queue of %d full)",
                            self._queue.maxlen,
                        )
                        self._overflowing = True
                self._queue.append(st)
        elif f.type == P.MSG_PONG:
            _, t_sent, _ = P.decode_pong(f.payload)
            self.rtt = time.monotonic() - t_sent
        elif f.type == P.MSG_PING:
            seq, t_sent = P.decode_ping(f.payload)
            self._sock.sendall(P.encode_pong(seq, t_sent, time.monotonic()))
        elif f.type == P.MSG_ERROR:
            code, text = P.decode_error(f.payload)
            raise LinkLost(f"brick sent ERROR {code}: {text}")
        elif f.type == P.MSG_BYE:
            raise LinkLost("brick said BYE (brick program stopped)")
        else:
            raise LinkLost(f"unexpected {f.name} frame from the brick")
