# ruff: noqa: UP031, UP032
# This file runs ON the EV3 brick (ev3dev-stretch: Python 3.5): no f-strings, no
# ``from __future__ import annotations``, no dataclasses, standard library only.
"""The brick's TCP server loop, independent of the hardware: handshake, STATE stream, CMDs, watchdog.

:class:`BrickServer` serves one laptop at a time over :mod:`protocol`.  It
answers HELLO with a CHALLENGE, accepts the laptop only if its AUTH proves
it holds the shared token (:mod:`auth`; a wrong or missing one: ERROR
``ERR_AUTH``, connection closed, logged), then sends WELCOME (geometry,
rates, watchdog timeout), sends a STATE
frame ``rate`` times a second and applies every CMD (wheel speeds, clipped to
``max_wheel_speed`` keeping their ratio, so the robot's curve is kept).

Safety: the motors stop when

* the **watchdog** fires: no frame (CMD or PING) for ``watchdog_s`` seconds,
  e.g. the laptop hung, the Wi-Fi dropped or the laptop program was killed;
* the connection closes or breaks (BYE, EOF, reset, garbage, a frame left
  half-sent for ``frame_timeout`` seconds, a wrong protocol version, no HELLO);
* a CMD arrives whose payload is malformed (it is logged and dropped, the
  link stays up: the next good CMD drives again);
* the server closes (:meth:`BrickServer.close` stops the motors first).

Every limit (rate, watchdog, speed limit, timeouts) must be a positive finite
number (:func:`check_limit`): a negative speed limit would turn the clipping
into a sign flip, an infinite watchdog would never fire.

A laptop that stops *reading* does not block the brick: STATE frames beyond
``out_limit`` unsent bytes are dropped (and counted in the log); the
encoders are absolute, so the laptop's odometry loses samples, not position.
A new laptop replaces a connection that has been silent longer than the
watchdog timeout (a Wi-Fi drop the brick never saw as a reset); otherwise it
is refused as busy.

The real robot runs it over :class:`brick.EV3Hardware`; the simulated brick
(``lego_slam.ev3.sim_brick``) over the kit's robot model.
"""

import logging
import math
import random
import select
import socket
import time

try:  # inside the kit
    from . import auth
    from . import protocol as P
except (ImportError, SystemError):  # on the brick, side by side with protocol.py and auth.py
    # (Python 3.5 raises SystemError for a relative import in a script)
    import auth  # type: ignore[no-redef]
    import protocol as P  # type: ignore[no-redef]

LOG = logging.getLogger("lego_slam.ev3.brick")

#: malformed frames logged one by one before the log keeps to every 100th
MALFORMED_LOGGED = 3


def check_limit(name, value):
    """``float(value)`` if it is a positive finite number, else ``ValueError`` naming ``name``.

    Examples
    --------
    >>> check_limit("max_wheel_speed", 900)
    900.0
    >>> check_limit("max_wheel_speed", -900.0)
    Traceback (most recent call last):
    ...
    ValueError: max_wheel_speed must be a positive finite number, got -900.0
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError("%s must be a positive finite number, got %r" % (name, value)) from None
    if not (v > 0 and math.isfinite(v)):
        raise ValueError("%s must be a positive finite number, got %r" % (name, value))
    return v


class Watchdog:
    """Fires when nothing was heard for ``timeout`` seconds.

    Examples
    --------
    >>> w = Watchdog(0.5)
    >>> w.feed(10.0)
    >>> w.expired(10.4), w.expired(10.6)
    (False, True)
    """

    def __init__(self, timeout):
        self.timeout = check_limit("watchdog timeout", timeout)
        self.last = None

    def feed(self, t):
        self.last = t

    def silence(self, t):
        """Seconds since the last feed (infinite if never fed)."""
        return float("inf") if self.last is None else t - self.last

    def expired(self, t):
        return self.silence(t) > self.timeout


def limit_command(left, right, max_speed):
    """Clip wheel set-points to ``|v| <= max_speed`` by scaling both (keeps the curve).

    Examples
    --------
    >>> limit_command(1200.0, 600.0, 900.0)
    (900.0, 450.0)
    >>> limit_command(-100.0, 50.0, 900.0)
    (-100.0, 50.0)
    """
    max_speed = check_limit("max_speed", max_speed)
    if not (math.isfinite(left) and math.isfinite(right)):
        return 0.0, 0.0  # never passed to the motors (decode_cmd refuses them first)
    peak = max(abs(left), abs(right))
    if peak <= max_speed:
        return float(left), float(right)
    k = max_speed / peak
    return left * k, right * k


class BrickServer:
    """The brick's TCP server loop, independent of the hardware.

    Parameters
    ----------
    hardware : object
        ``read(t) -> (left, right, left_speed, right_speed, gyro_angle, gyro_rate, flags)``
        in ticks, ticks/s, deg, deg/s (clockwise), ``drive(left, right)`` ticks/s,
        ``stop()``, ``close()``.
    geometry : dict
        ``wheel_radius``, ``track_width`` (m), ``ticks_per_rev`` sent in WELCOME.
    host, port : str, int
        Where to listen (port 0: an ephemeral port, see :attr:`port`).
    rate : float
        STATE frames per second.
    watchdog_s : float
        Motors stop after this much silence from the laptop.
    max_wheel_speed : float
        Set-point limit, ticks/s (an EV3 large motor manages about 1000).
    token : bytes
        The shared token (:mod:`auth`); required: a laptop must prove it holds it.
    handshake_timeout, frame_timeout : float
        Seconds allowed for the HELLO and for completing a started frame.
    out_limit : int
        Unsent bytes beyond which STATE frames are dropped.
    clock : callable
        Monotonic seconds (the STATE time stamps).
    on_state : callable or None
        Called with every STATE tuple sent (the simulated brick records them).
    sndbuf : int or None
        ``SO_SNDBUF`` of accepted connections (tests use a small one).
    """

    def __init__(
        self,
        hardware,
        geometry,
        host="127.0.0.1",
        port=P.DEFAULT_PORT,
        rate=50.0,
        watchdog_s=0.5,
        max_wheel_speed=900.0,
        handshake_timeout=2.0,
        frame_timeout=1.0,
        out_limit=4096,
        clock=time.monotonic,
        on_state=None,
        sndbuf=None,
        name="ev3",
        token=None,
    ):
        if token is None or len(token) < auth.MIN_TOKEN_LENGTH:
            raise ValueError(
                "BrickServer needs the shared token (at least %d bytes, see auth.load_or_create_token)"
                % auth.MIN_TOKEN_LENGTH
            )
        self.token = bytes(token)
        self.hw = hardware
        self.rate = check_limit("rate", rate)
        self.watchdog = Watchdog(watchdog_s)
        self.max_wheel_speed = check_limit("max_wheel_speed", max_wheel_speed)
        self.handshake_timeout = check_limit("handshake_timeout", handshake_timeout)
        self.frame_timeout = check_limit("frame_timeout", frame_timeout)
        self.out_limit = int(check_limit("out_limit", out_limit))
        self.clock = clock
        self.on_state = on_state
        self.sndbuf = sndbuf
        self.session = random.getrandbits(32)
        self.welcome = dict(geometry)
        self.welcome.update(
            state_rate_hz=self.rate,
            watchdog_s=float(watchdog_s),
            max_wheel_speed=self.max_wheel_speed,
            session=self.session,
            name=name,
        )
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, port))
        self.listener.listen(2)
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.conn = None
        self.peer = None
        self.driving = False
        self.setpoint = (0.0, 0.0)
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        self.last_trip = None  # (time of the trip, time of the last frame before it), brick clock
        self.dropped = 0
        self.connections = 0
        self.malformed = 0  # well-framed frames whose payload did not decode (dropped)
        self.last_drop = None  # why the last connection was closed
        self.auth_failures = 0
        self.seq = 0
        self._reset_link()

    # -- connection bookkeeping ------------------------------------------------
    def _reset_link(self):
        self.decoder = P.FrameDecoder()
        self.ready = False
        self.nonce = None  # the CHALLENGE sent to this connection (None: no HELLO yet)
        self.out = b""
        self.partial_since = None
        self.accepted_at = None

    def _stop_motors(self):
        self.hw.stop()
        self.driving = False
        self.setpoint = (0.0, 0.0)

    def _drop(self, reason, level=logging.WARNING, code=None, text=None):
        """Close the laptop's connection (after an ERROR frame if ``code``) and stop the motors."""
        if self.conn is None:
            return
        LOG.log(level, "laptop %s: %s; motors stopped, waiting for a new connection", self.peer, reason)
        self.last_drop = reason
        self._stop_motors()
        if code is not None:
            try:
                self.conn.setblocking(True)
                self.conn.settimeout(0.2)
                self.conn.sendall(P.encode_error(code, text or reason))
            except OSError:
                pass
        try:  # read what the laptop already sent, so that closing sends FIN, not a reset that
            # would destroy our last frame (ERROR or BYE) in the laptop's receive buffer
            self.conn.setblocking(False)
            for _ in range(16):
                if not self.conn.recv(4096):
                    break
        except OSError:
            pass
        try:
            self.conn.close()
        except OSError:
            pass
        self.conn = None
        self._reset_link()

    def _accept(self, now):
        try:
            conn, addr = self.listener.accept()
        except OSError:
            return
        peer = "%s:%d" % addr[:2]
        if self.conn is not None and self.watchdog.expired(now):
            # the old link went silent (Wi-Fi drop): the laptop that calls again gets the robot
            self._drop("silent for %.1f s, replaced by %s" % (self.watchdog.silence(now), peer))
        if self.conn is not None:
            LOG.warning("refused %s: laptop %s is already connected", peer, self.peer)
            try:
                conn.settimeout(0.2)
                conn.sendall(P.encode_error(P.ERR_BUSY, "another laptop is connected"))
            except OSError:
                pass
            conn.close()
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if self.sndbuf:
            conn.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.sndbuf)
        conn.setblocking(False)
        self.conn, self.peer = conn, peer
        self._reset_link()
        self.accepted_at = now
        self.connections += 1
        LOG.info("laptop %s connected", peer)

    # -- incoming frames -------------------------------------------------------
    def _read(self, now):
        try:
            data = self.conn.recv(4096)
        except BlockingIOError:
            return
        except OSError as exc:
            self._drop("connection broken (%s)" % exc)
            return
        if not data:
            self._drop("closed the connection", logging.INFO)
            return
        try:
            frames = self.decoder.feed(data)
        except P.VersionMismatch as exc:
            self._drop("wrong protocol version: %s" % exc, code=exc.code)
            return
        except P.ProtocolError as exc:
            self._drop("protocol error: %s" % exc, code=exc.code)
            return
        self.partial_since = (self.partial_since or now) if self.decoder.pending else None
        for frame in frames:
            if self.conn is None:
                return
            try:
                self._handle(frame, now)
            except P.ProtocolError as exc:
                self._drop("protocol error: %s" % exc, code=exc.code)
                return

    def _handle(self, frame, now):
        if not self.ready:
            self._handshake(frame, now)
            return
        t = frame.type
        if t == P.MSG_CMD:
            cmd = self._decode(frame, P.decode_cmd)
            if cmd is None:
                if self.driving:
                    self._stop_motors()
                    LOG.warning(
                        "laptop %s: a malformed CMD; motors stopped until the next good one", self.peer
                    )
                return
            left, right = limit_command(cmd[1], cmd[2], self.max_wheel_speed)
            self.watchdog.feed(now)
            if (left, right) != self.setpoint:
                # a zero command is an ordinary set-point (the hardware ramps or holds);
                # only the safety stops (watchdog, link lost) brake
                self.hw.drive(left, right)
            self.setpoint = (left, right)
            self.driving = (left, right) != (0.0, 0.0)
            self.watchdog_tripped = False
        elif t == P.MSG_PING:
            ping = self._decode(frame, P.decode_ping)
            if ping is not None:
                self.watchdog.feed(now)
                self.out += P.encode_pong(ping[0], ping[1], now)
        elif t == P.MSG_PONG:
            if self._decode(frame, P.decode_pong) is not None:
                self.watchdog.feed(now)
        elif t == P.MSG_BYE:
            self._drop("said BYE", logging.INFO)
        elif t == P.MSG_ERROR:
            code, text = P.decode_error(frame.payload)
            self._drop("sent ERROR %d (%s)" % (code, text))
        else:
            raise P.ProtocolError("unexpected %s frame from the laptop" % frame.name, P.ERR_UNKNOWN_TYPE)

    def _decode(self, frame, decode):
        """``decode(frame.payload)``, or None after logging a malformed payload (the frame is dropped)."""
        try:
            return decode(frame.payload)
        except P.ProtocolError as exc:
            self.malformed += 1
            if self.malformed <= MALFORMED_LOGGED or self.malformed % 100 == 0:
                LOG.warning(
                    "laptop %s: dropped a malformed %s frame (%s); %d so far",
                    self.peer, frame.name, exc, self.malformed,
                )  # fmt: skip
            return None

    def _handshake(self, frame, now):
        """HELLO → CHALLENGE, AUTH → WELCOME; anything else, or a wrong token, closes the connection."""
        if self.nonce is None:
            if frame.type != P.MSG_HELLO:
                raise P.ProtocolError("expected HELLO first, got %s" % frame.name, P.ERR_HANDSHAKE)
            if frame.version != P.PROTOCOL_VERSION:
                self._drop(
                    "wrong protocol version: laptop speaks v%d, brick speaks v%d"
                    % (frame.version, P.PROTOCOL_VERSION),
                    code=P.ERR_VERSION,
                    text="brick speaks protocol v%d, laptop v%d" % (P.PROTOCOL_VERSION, frame.version),
                )
                return
            LOG.info(
                "laptop %s is %r (protocol v%d)", self.peer, P.decode_hello(frame.payload), frame.version
            )
            self.nonce = auth.new_nonce()
            self.out += P.encode_challenge(self.nonce)
            return
        if frame.type != P.MSG_AUTH:
            self._refuse("sent %s instead of AUTH (no token)" % frame.name)
            return
        answer = P.decode_auth(frame.payload)
        if not auth.verify(self.token, self.nonce, answer):
            self._refuse("wrong token (HMAC mismatch)")
            return
        LOG.info("laptop %s authenticated", self.peer)
        self.out += P.encode_welcome(self.welcome)
        self.ready = True
        self.watchdog.feed(now)

    def _refuse(self, why):
        self.auth_failures += 1
        self._drop(
            "refused: %s; connection closed" % why,
            code=P.ERR_AUTH,
            text="authentication failed: the laptop needs the brick's token file",
        )

    # -- periodic work -----------------------------------------------------------
    def tick(self, now):
        """Watchdog, timeouts, one STATE frame; called ``rate`` times a second."""
        if self.driving and self.watchdog.expired(now):
            self._stop_motors()
            self.watchdog_tripped = True
            self.watchdog_trips += 1
            self.last_trip = (now, self.watchdog.last)
            LOG.warning(
                "watchdog: no frame from the laptop for %.2f s (timeout %.2f s); motors stopped",
                self.watchdog.silence(now),
                self.watchdog.timeout,
            )
        if self.conn is not None and not self.ready and now - self.accepted_at > self.handshake_timeout:
            self._drop(
                "no HELLO within %.1f s" % self.handshake_timeout,
                code=P.ERR_HANDSHAKE,
            )
        if self.conn is not None and self.partial_since is not None:
            if now - self.partial_since > self.frame_timeout:
                self._drop(
                    "half-sent frame: %d bytes of an incomplete frame for %.1f s"
                    % (self.decoder.pending, now - self.partial_since),
                    code=P.ERR_TIMEOUT,
                )
        reading = self.hw.read(now)
        flags = reading[6]
        if self.watchdog_tripped:
            flags |= P.FLAG_WATCHDOG
        if not self.driving:
            flags |= P.FLAG_STOPPED
        state = (self.seq, now) + tuple(reading[:6]) + (flags,)
        if self.conn is None or not self.ready:
            return
        frame = P.encode_state(*state)
        if len(self.out) + len(frame) > self.out_limit:
            self.dropped += 1
            if self.dropped == 1:
                LOG.warning("laptop %s is not reading: dropping STATE frames (send buffer full)", self.peer)
            return
        if self.dropped:
            LOG.info("laptop %s reads again after %d dropped STATE frames", self.peer, self.dropped)
            self.dropped = 0
        self.out += frame
        self.seq += 1
        if self.on_state is not None:
            self.on_state(state)

    def _flush(self):
        if self.conn is None or not self.out:
            return
        try:
            sent = self.conn.send(self.out)
        except BlockingIOError:
            return
        except OSError as exc:
            self._drop("connection broken while sending (%s)" % exc)
            return
        self.out = self.out[sent:]

    def poll(self, timeout):
        """Wait up to ``timeout`` seconds for the network and handle what came."""
        rlist = [self.listener] + ([self.conn] if self.conn is not None else [])
        wlist = [self.conn] if (self.conn is not None and self.out) else []
        try:
            readable, writable, _ = select.select(rlist, wlist, [], max(0.0, timeout))
        except (OSError, ValueError):
            return
        now = self.clock()
        if self.listener in readable:
            self._accept(now)
        if self.conn is not None and self.conn in readable:
            self._read(now)
        if self.conn is not None and self.out:
            self._flush()

    def serve(self, should_stop=None, duration=None):
        """Run the loop until ``should_stop()`` is true or ``duration`` seconds passed."""
        period = 1.0 / self.rate
        start = next_tick = self.clock()
        while True:
            now = self.clock()
            if (should_stop is not None and should_stop()) or (
                duration is not None and now - start > duration
            ):
                return
            self.poll(min(next_tick - now, 0.05))
            now = self.clock()
            if now >= next_tick:
                self.tick(now)
                self._flush()
                next_tick += period
                if next_tick < now:  # fell behind: do not try to catch up
                    next_tick = now + period

    def close(self):
        """Stop the motors (first, whatever fails after), say BYE, close every socket."""
        try:
            self._stop_motors()
            LOG.info("brick program stopping: motors stopped")
        finally:
            if self.conn is not None:
                try:
                    self.conn.setblocking(True)
                    self.conn.settimeout(0.2)
                    self.conn.sendall(P.encode_bye())
                except OSError:
                    pass
                self._drop("brick program stopping", logging.INFO)
            self.listener.close()
            self.hw.close()
