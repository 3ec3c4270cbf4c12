# ruff: noqa: UP031, UP032
# This file also runs on the EV3 brick (ev3dev-stretch: Python 3.5): no f-strings,
# no ``from __future__ import annotations``, no dataclasses, standard library only.
"""The laptop ↔ EV3 link: a small, versioned binary protocol over one TCP connection.

Every message is one **frame**: a fixed 6-byte little-endian header followed by
``length`` payload bytes (see ``docs/ev3_protocol.md`` for the full table)::

    offset  size  field
    0       2     magic   b"L3"
    2       1     version PROTOCOL_VERSION (2)
    3       1     type    one of the MSG_* codes below
    4       2     length  payload bytes, 0..MAX_PAYLOAD (uint16)

The handshake: the laptop sends HELLO, the brick answers CHALLENGE (a random
nonce), the laptop AUTH (``HMAC-SHA256(token, nonce)``, :mod:`.auth`), the
brick WELCOME, or ERROR ``ERR_AUTH`` and closes.  Version 2 added the
CHALLENGE/AUTH step (version 1 had none).

Units on the wire are the brick's own: encoder positions in **ticks** (one tick
= one degree of an EV3 large motor), speeds in ticks (degrees) per second, the
gyro in degrees and degrees per second **clockwise positive** (the EV3 sensor's
sign; the laptop flips it to ROS's counter-clockwise), brick time in seconds
of its monotonic clock.  Geometry in the WELCOME frame is in metres.

The header and the HELLO, WELCOME and ERROR payloads keep their layout in
every protocol version, so two peers of different versions can still tell
each other so; any other frame of a foreign version is rejected.

Examples
--------
>>> frame = encode_cmd(7, 90.0, -90.0)
>>> len(frame), frame[:2]
(18, b'L3')
>>> dec = FrameDecoder()
>>> [(f.type == MSG_CMD, decode_cmd(f.payload)) for f in dec.feed(frame)]
[(True, (7, 90.0, -90.0))]
"""

import struct

PROTOCOL_VERSION = 2
MAGIC = b"L3"
HEADER = struct.Struct("<2sBBH")
HEADER_SIZE = HEADER.size  # 6
MAX_PAYLOAD = 512
DEFAULT_PORT = 8757

MSG_HELLO = 0x01  # laptop -> brick: client name (utf-8)
MSG_WELCOME = 0x02  # brick -> laptop: geometry, rates, watchdog
MSG_CHALLENGE = 0x03  # brick -> laptop: a random nonce (after HELLO)
MSG_AUTH = 0x04  # laptop -> brick: HMAC-SHA256(token, nonce)
MSG_STATE = 0x10  # brick -> laptop: encoders, speeds, gyro, flags
MSG_CMD = 0x20  # laptop -> brick: wheel speed set-points
MSG_PING = 0x30  # either way: keepalive / round-trip time
MSG_PONG = 0x31  # answer to PING
MSG_ERROR = 0x7E  # either way: code + text, the sender closes afterwards
MSG_BYE = 0x7F  # either way: orderly goodbye (the brick stops the motors)

MSG_NAMES = {
    MSG_HELLO: "HELLO",
    MSG_WELCOME: "WELCOME",
    MSG_CHALLENGE: "CHALLENGE",
    MSG_AUTH: "AUTH",
    MSG_STATE: "STATE",
    MSG_CMD: "CMD",
    MSG_PING: "PING",
    MSG_PONG: "PONG",
    MSG_ERROR: "ERROR",
    MSG_BYE: "BYE",
}
#: frames whose layout never changes between versions
VERSION_STABLE = (MSG_HELLO, MSG_WELCOME, MSG_ERROR)

ERR_VERSION = 1  # protocol versions differ
ERR_BAD_FRAME = 2  # bad magic, oversize or malformed payload
ERR_BUSY = 3  # another laptop is connected
ERR_HANDSHAKE = 4  # first frame was not HELLO, or HELLO came too late
ERR_UNKNOWN_TYPE = 5
ERR_TIMEOUT = 6  # a frame was left half-sent
ERR_AUTH = 7  # no AUTH, or a wrong one (the laptop does not have the brick's token)

#: WELCOME: wheel_radius m, track_width m, ticks_per_rev, state_rate_hz, watchdog_s,
#: max_wheel_speed deg/s, session id; then the brick's name (utf-8)
WELCOME = struct.Struct("<ddHdddI")
#: STATE: seq, brick time s, left/right position ticks, left/right speed ticks/s,
#: gyro angle deg (CW), gyro rate deg/s (CW), flags
STATE = struct.Struct("<IdiiffiiB")
CMD = struct.Struct("<Iff")  # seq, left, right set-points in ticks/s
PING = struct.Struct("<Id")  # seq, sender time s
PONG = struct.Struct("<Idd")  # seq, echoed sender time s, answering side's time s
ERROR = struct.Struct("<H")  # code; then text (utf-8)

FLAG_WATCHDOG = 0x01  # motors were stopped by the watchdog since the last command
FLAG_NO_GYRO = 0x02  # no gyro connected: angle and rate are 0
FLAG_STOPPED = 0x04  # the motors are stopped (no set-point in force)


class ProtocolError(Exception):
    """A frame that breaks the protocol (bad magic, oversize, malformed payload)."""

    def __init__(self, message, code=ERR_BAD_FRAME):
        Exception.__init__(self, message)
        self.code = code


class VersionMismatch(ProtocolError):
    """The peer speaks another protocol version."""

    def __init__(self, message, theirs):
        ProtocolError.__init__(self, message, ERR_VERSION)
        self.theirs = theirs


class Frame:
    """One decoded frame: ``version``, ``type`` (MSG_*), ``payload`` (bytes)."""

    __slots__ = ("version", "type", "payload")

    def __init__(self, version, type_, payload):
        self.version = version
        self.type = type_
        self.payload = payload

    @property
    def name(self):
        return MSG_NAMES.get(self.type, "0x%02x" % self.type)

    def __repr__(self):
        return "Frame(v%d %s, %d bytes)" % (self.version, self.name, len(self.payload))


def encode(type_, payload=b"", version=PROTOCOL_VERSION):
    """One frame (header + payload) as bytes."""
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError("payload of %d bytes exceeds MAX_PAYLOAD=%d" % (len(payload), MAX_PAYLOAD))
    return HEADER.pack(MAGIC, version, type_, len(payload)) + payload


class FrameDecoder:
    """Incremental decoder of a byte stream into frames.

    ``feed(data)`` returns the complete frames so far and keeps a partial one
    buffered (``pending`` bytes).  It raises :class:`ProtocolError` on bad
    magic, an oversize length or an unknown type, and :class:`VersionMismatch`
    on a frame of another version unless its type is in ``VERSION_STABLE``.
    There is no resynchronisation: a peer that sends garbage is not a peer,
    the caller closes the connection.
    """

    def __init__(self, version=PROTOCOL_VERSION):
        self.version = version
        self._buf = b""
        self.received = 0  # bytes consumed so far (for error messages)

    @property
    def pending(self):
        """Bytes of an incomplete frame held back."""
        return len(self._buf)

    def feed(self, data):
        self._buf += data
        frames = []
        while len(self._buf) >= HEADER_SIZE:
            magic, version, type_, length = HEADER.unpack_from(self._buf)
            if magic != MAGIC:
                raise ProtocolError(
                    "bad magic %r at stream byte %d (expected %r): not an EV3 protocol peer"
                    % (bytes(self._buf[:2]), self.received, MAGIC)
                )
            if length > MAX_PAYLOAD:
                raise ProtocolError(
                    "frame length %d at stream byte %d exceeds MAX_PAYLOAD=%d"
                    % (length, self.received, MAX_PAYLOAD)
                )
            if type_ not in MSG_NAMES:
                raise ProtocolError("unknown message type 0x%02x" % type_, ERR_UNKNOWN_TYPE)
            if version != self.version and type_ not in VERSION_STABLE:
                raise VersionMismatch(
                    "peer sent a v%d %s frame, this side speaks v%d"
                    % (version, MSG_NAMES[type_], self.version),
                    version,
                )
            if len(self._buf) < HEADER_SIZE + length:
                break
            frames.append(Frame(version, type_, bytes(self._buf[HEADER_SIZE : HEADER_SIZE + length])))
            self._buf = self._buf[HEADER_SIZE + length :]
            self.received += HEADER_SIZE + length
        return frames


def _unpack(st, payload, name, exact=True):
    if len(payload) < st.size or (exact and len(payload) != st.size):
        raise ProtocolError("%s payload of %d bytes, expected %d" % (name, len(payload), st.size))
    return st.unpack_from(payload)


def _text(raw, name):
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ProtocolError("%s text is not valid utf-8" % name) from None


def encode_hello(name="laptop", version=PROTOCOL_VERSION):
    return encode(MSG_HELLO, name.encode("utf-8")[:64], version)


def decode_hello(payload):
    """Client name."""
    return _text(payload, "HELLO")


def encode_welcome(geometry, version=PROTOCOL_VERSION):
    """``geometry``: a dict with the keys of :func:`decode_welcome`."""
    g = geometry
    body = WELCOME.pack(
        g["wheel_radius"],
        g["track_width"],
        int(g["ticks_per_rev"]),
        g["state_rate_hz"],
        g["watchdog_s"],
        g["max_wheel_speed"],
        int(g.get("session", 0)) & 0xFFFFFFFF,
    )
    return encode(MSG_WELCOME, body + g.get("name", "ev3").encode("utf-8")[:64], version)


def decode_welcome(payload):
    """Dict: wheel_radius (m), track_width (m), ticks_per_rev, state_rate_hz, watchdog_s,
    max_wheel_speed (ticks/s), session, name."""
    values = _unpack(WELCOME, payload, "WELCOME", exact=False)
    keys = ("wheel_radius", "track_width", "ticks_per_rev", "state_rate_hz", "watchdog_s")
    out = dict(zip(keys + ("max_wheel_speed", "session"), values))
    out["name"] = _text(payload[WELCOME.size :], "WELCOME")
    for k in keys + ("max_wheel_speed",):
        if not 0 < out[k] < float("inf"):
            raise ProtocolError("WELCOME field %s must be positive and finite, got %r" % (k, out[k]))
    return out


def encode_challenge(nonce):
    return encode(MSG_CHALLENGE, bytes(nonce))


def decode_challenge(payload):
    """The nonce (16..MAX_PAYLOAD bytes)."""
    if len(payload) < 16:
        raise ProtocolError("CHALLENGE nonce of %d bytes, expected at least 16" % len(payload))
    return bytes(payload)


def encode_auth(answer):
    return encode(MSG_AUTH, bytes(answer))


def decode_auth(payload):
    """The laptop's HMAC (32 bytes)."""
    if len(payload) != 32:
        raise ProtocolError("AUTH payload of %d bytes, expected 32" % len(payload), ERR_AUTH)
    return bytes(payload)


def encode_state(seq, t, left, right, left_speed, right_speed, gyro_angle, gyro_rate, flags):
    body = STATE.pack(
        seq & 0xFFFFFFFF,
        t,
        int(left),
        int(right),
        left_speed,
        right_speed,
        int(gyro_angle),
        int(gyro_rate),
        flags,
    )
    return encode(MSG_STATE, body)


def decode_state(payload):
    """Tuple ``(seq, t, left, right, left_speed, right_speed, gyro_angle, gyro_rate, flags)``."""
    return _unpack(STATE, payload, "STATE")


def encode_cmd(seq, left, right):
    """Wheel set-points in ticks (degrees) per second."""
    return encode(MSG_CMD, CMD.pack(seq & 0xFFFFFFFF, left, right))


def decode_cmd(payload):
    """``(seq, left, right)``, ticks/s; non-finite set-points are a protocol error."""
    seq, left, right = _unpack(CMD, payload, "CMD")
    if not (abs(left) < float("inf") and abs(right) < float("inf")):
        raise ProtocolError("CMD set-points must be finite, got %r, %r" % (left, right))
    return seq, left, right


def encode_ping(seq, t):
    return encode(MSG_PING, PING.pack(seq & 0xFFFFFFFF, t))


def decode_ping(payload):
    return _unpack(PING, payload, "PING")


def encode_pong(seq, t_sent, t_here):
    return encode(MSG_PONG, PONG.pack(seq & 0xFFFFFFFF, t_sent, t_here))


def decode_pong(payload):
    return _unpack(PONG, payload, "PONG")


def encode_error(code, text, version=PROTOCOL_VERSION):
    return encode(MSG_ERROR, ERROR.pack(code) + text.encode("utf-8")[: MAX_PAYLOAD - ERROR.size], version)


def decode_error(payload):
    """``(code, text)``."""
    (code,) = _unpack(ERROR, payload, "ERROR", exact=False)
    return code, payload[ERROR.size :].decode("utf-8", "replace")


def encode_bye():
    return encode(MSG_BYE)
