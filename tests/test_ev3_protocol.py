"""The EV3 wire protocol (v2): round trips, version handling, malformed input, Python 3.5 syntax."""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import pytest
from helpers import EV3_WELCOME

from lego_slam.ev3 import auth, brick, brick_server
from lego_slam.ev3 import protocol as P


def test_every_message_round_trips_through_a_byte_stream_split_anywhere():
    geom = {
        "wheel_radius": 0.028, "track_width": 0.125, "ticks_per_rev": 360, "state_rate_hz": 50.0,
        "watchdog_s": 0.5, "max_wheel_speed": 900.0, "session": 0xDEADBEEF, "name": "ev3dev",
    }  # fmt: skip
    stream = (
        P.encode_hello("laptop")
        + P.encode_challenge(bytes(range(32)))
        + P.encode_auth(bytes(32))
        + P.encode_welcome(geom)
        + P.encode_state(3, 12.25, -5, 1_000_000, 180.0, -90.0, -721, 15, P.FLAG_WATCHDOG)
        + P.encode_cmd(9, 204.5, -204.5)
        + P.encode_ping(4, 1.5)
        + P.encode_pong(4, 1.5, 2.75)
        + P.encode_error(P.ERR_BUSY, "another laptop is connected")
        + P.encode_bye()
    )
    for split in (1, 5, 6, 7, 37, 80, len(stream) - 1):
        dec = P.FrameDecoder()
        frames = dec.feed(stream[:split]) + dec.feed(stream[split:])
        assert dec.pending == 0
        assert [f.name for f in frames] == [
            "HELLO",
            "CHALLENGE",
            "AUTH",
            "WELCOME",
            "STATE",
            "CMD",
            "PING",
            "PONG",
            "ERROR",
            "BYE",
        ]
    assert P.decode_hello(frames[0].payload) == "laptop"
    assert P.decode_challenge(frames[1].payload) == bytes(range(32))
    assert P.decode_auth(frames[2].payload) == bytes(32)
    frames = frames[:1] + frames[3:]
    w = P.decode_welcome(frames[1].payload)
    assert w["session"] == 0xDEADBEEF and w["name"] == "ev3dev" and w["ticks_per_rev"] == 360
    assert math.isclose(w["wheel_radius"], 0.028, rel_tol=1e-6)
    assert P.decode_state(frames[2].payload) == (3, 12.25, -5, 1_000_000, 180.0, -90.0, -721, 15, 1)
    assert P.decode_cmd(frames[3].payload) == (9, 204.5, -204.5)
    assert P.decode_pong(frames[5].payload) == (4, 1.5, 2.75)
    assert P.decode_error(frames[6].payload) == (P.ERR_BUSY, "another laptop is connected")


def test_a_frame_of_another_version_is_rejected_but_hello_and_error_still_decode():
    dec = P.FrameDecoder()
    [hello] = dec.feed(P.encode_hello("old", version=9))
    assert hello.version == 9  # HELLO keeps its layout: the brick can answer "wrong version"
    [err] = dec.feed(P.encode_error(P.ERR_VERSION, "v9", version=9))
    assert P.decode_error(err.payload) == (P.ERR_VERSION, "v9")
    with pytest.raises(P.VersionMismatch, match="v9 CMD frame, this side speaks v2") as info:
        P.FrameDecoder().feed(P.encode(P.MSG_CMD, b"\0" * 12, version=9))
    assert info.value.theirs == 9 and info.value.code == P.ERR_VERSION


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"GET / HTTP/1.1\r\n", "bad magic b'GE' at stream byte 0"),
        (P.HEADER.pack(P.MAGIC, 1, P.MSG_STATE, P.MAX_PAYLOAD + 1), "exceeds MAX_PAYLOAD=512"),
        (P.HEADER.pack(P.MAGIC, 1, 0x55, 0), "unknown message type 0x55"),
    ],
)
def test_garbage_is_a_protocol_error_naming_the_problem(data, message):
    with pytest.raises(P.ProtocolError, match=message.replace("(", r"\(")):
        P.FrameDecoder().feed(data)


def test_malformed_payloads_are_protocol_errors():
    with pytest.raises(P.ProtocolError, match="CMD payload of 4 bytes, expected 12"):
        P.decode_cmd(b"\0" * 4)
    with pytest.raises(P.ProtocolError, match="set-points must be finite"):
        P.decode_cmd(P.CMD.pack(1, float("nan"), 0.0))
    bad = {**EV3_WELCOME, "wheel_radius": 0.0}
    with pytest.raises(P.ProtocolError, match="wheel_radius must be positive"):
        P.decode_welcome(P.FrameDecoder().feed(P.encode_welcome(bad))[0].payload)
    with pytest.raises(P.ProtocolError, match="exceeds MAX_PAYLOAD"):
        P.encode(P.MSG_HELLO, b"x" * 600)


def test_half_a_frame_is_held_back_not_decoded():
    frame = P.encode_cmd(1, 10.0, 10.0)
    dec = P.FrameDecoder()
    assert dec.feed(frame[:10]) == [] and dec.pending == 10
    assert [f.name for f in dec.feed(frame[10:])] == ["CMD"] and dec.pending == 0


def test_watchdog_and_command_limits():
    w = brick_server.Watchdog(0.5)
    assert w.expired(0.0)  # never fed: expired
    w.feed(1.0)
    assert not w.expired(1.5) and w.expired(1.5001)
    assert brick_server.limit_command(-1800.0, 900.0, 900.0) == (-900.0, 450.0)  # ratio (the curve) kept
    with pytest.raises(ValueError, match="positive"):
        brick_server.Watchdog(0.0)


@pytest.mark.parametrize("module", [P, auth, brick_server, brick])
def test_brick_side_files_use_only_python_3_5_syntax(module):
    """ev3dev-stretch ships Python 3.5: no f-strings, variable annotations, walrus, future annotations."""
    tree = ast.parse(Path(module.__file__).read_text())
    banned = (ast.JoinedStr, ast.AnnAssign, ast.NamedExpr)
    found = [type(n).__name__ for n in ast.walk(tree) if isinstance(n, banned)]
    found += [
        "__future__" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "__future__"
    ]
    found += ["dataclasses" for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)
              and "dataclasses" in ([a.name for a in n.names] if isinstance(n, ast.Import) else [n.module])]  # fmt: skip
    assert found == []
    # a trailing comma after *args / **kwargs (which a formatter may add) is a SyntaxError before 3.6
    assert re.search(r"\*\w+,\s*\)", Path(module.__file__).read_text()) is None


def test_the_brick_program_runs_as_a_plain_script_from_the_three_copied_files(tmp_path):
    """As on the EV3: the files side by side in a folder, no kit installed, ev3dev2 not needed for --help."""
    import shutil
    import subprocess
    import sys

    for m in (P, auth, brick_server, brick):
        shutil.copy(m.__file__, tmp_path)
    env = {"PATH": "/usr/bin:/bin", "PYTHONNOUSERSITE": "1"}
    res = subprocess.run(
        [sys.executable, "-S", "brick.py", "--help"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode == 0, res.stderr
    assert "lego-slam EV3 brick program (protocol v2)" in res.stdout and "--watchdog" in res.stdout
