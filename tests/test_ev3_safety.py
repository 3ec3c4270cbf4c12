"""The robot chain fails safe: bad limits refused, watchdogs, every ending stops the motors, the token.

Everything runs on 127.0.0.1 against the simulated brick or the real ``brick.py``
(copied beside a stand-in ``ev3dev2`` that logs every motor command to a file);
every wait is bounded and every process is ended in ``finally``.
"""

from __future__ import annotations

import math
import os
import select
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import logged, wait_until

from lego_slam.cli import main as cli_main
from lego_slam.core.errors import ConfigError
from lego_slam.ev3 import auth, brick, brick_server
from lego_slam.ev3 import protocol as P
from lego_slam.ev3.brick_server import BrickServer, limit_command
from lego_slam.ev3.client import EV3Client, Limits, load_token
from lego_slam.ev3.driver_node import DRIVER_DEFAULTS, check_params
from lego_slam.ev3.sim_brick import SimBrick, SimulatedEV3

BAD = [-0.3, 0.0, math.nan, math.inf, -math.inf]
GEOMETRY = {"wheel_radius": 0.028, "track_width": 0.125, "ticks_per_rev": 360}
TOKEN = b"0123456789abcdef0123456789abcdef"


def stopped(b):
    return not b.server.driving and np.all(b.hardware.wheel_speeds() == 0)


@pytest.fixture
def sim():
    b = SimBrick(seed=21, watchdog_s=2.0, token=TOKEN).start()
    try:
        yield b
    finally:
        b.stop()


class RawLaptop:
    """A hand-made laptop speaking the protocol frame by frame."""

    def __init__(self, port):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=2.0)
        self.dec = P.FrameDecoder()

    def read_until(self, type_, timeout=2.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                data = self.sock.recv(4096)
            except (ConnectionResetError, TimeoutError):
                return None
            if not data:
                return None
            for f in self.dec.feed(data):
                if f.type in (type_, P.MSG_ERROR):
                    return f
        return None

    def hello(self):
        self.sock.sendall(P.encode_hello("raw"))
        return P.decode_challenge(self.read_until(P.MSG_CHALLENGE).payload)

    def login(self, token):
        nonce = self.hello()
        self.sock.sendall(P.encode_auth(auth.response(token, nonce)))
        return self.read_until(P.MSG_WELCOME)

    def close(self):
        self.sock.close()


# -- 1. limits ------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["max_speed", "max_turn_rate", "accel", "turn_accel"])
@pytest.mark.parametrize("value", BAD)
def test_client_limits_that_are_not_positive_finite_are_refused(field, value):
    with pytest.raises(ConfigError, match=f"{field} must be a positive finite number"):
        Limits(**{field: value})


@pytest.mark.parametrize(
    "option", ["cmd_rate", "command_timeout", "silence_timeout", "connect_timeout", "reconnect_delay"]
)
@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, math.inf])
def test_client_rates_and_timeouts_are_refused_before_anything_connects(option, value):
    with pytest.raises(ConfigError, match=option):
        EV3Client("127.0.0.1", 1, token=TOKEN, **{option: value})


@pytest.mark.parametrize("option", ["max_wheel_speed", "rate", "watchdog_s", "frame_timeout"])
@pytest.mark.parametrize("value", BAD)
def test_brick_limits_are_refused(option, value):
    with pytest.raises(ValueError, match="must be a positive finite number"):
        BrickServer(SimulatedEV3(), GEOMETRY, port=0, token=TOKEN, **{option: value})
    with pytest.raises(ValueError, match="max_speed must be a positive finite number"):
        limit_command(0.0, 0.0, value)


@pytest.mark.parametrize(
    ("key", "value"),
    [("max_speed", -0.3), ("max_turn_rate", math.nan), ("accel", math.inf), ("cmd_timeout", 0.0),
     ("cmd_rate", -20.0), ("silence_timeout", 0.0), ("wheel_radius", -0.028), ("port", 0)],
)  # fmt: skip
def test_driver_parameters_are_checked(key, value):
    assert check_params(dict(DRIVER_DEFAULTS)) is not None
    with pytest.raises(ConfigError, match=f"lego_driver parameter {key} must be"):
        check_params(dict(DRIVER_DEFAULTS, **{key: value}))


@pytest.mark.parametrize("option", ["--max-speed", "--watchdog", "--rate", "--wheel-radius"])
@pytest.mark.parametrize("value", ["-900", "0", "nan", "inf"])
def test_brick_program_options_are_refused_with_exit_2(option, value, capsys):
    with pytest.raises(SystemExit) as info:
        brick.argument_parser().parse_args([option, value])
    assert info.value.code == 2
    assert f"argument {option}: must be a positive finite number, got '{value}'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--max-speed", "-900"], "--max-speed must be a finite positive number, got -900"),
     (["--watchdog", "inf"], "--watchdog must be a finite positive number, got inf"),
     (["--rate", "nan"], "--rate must be a finite positive number, got nan")],
)  # fmt: skip
def test_sim_brick_options_are_refused_with_exit_2(argv, message, capsys, token_file):
    assert cli_main(["ev3", "sim-brick", "--port", "0", "--duration", "0", *argv]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"lego-slam ev3: error: {message}"]
    assert not token_file.exists()  # refused before anything was created


# -- 2. the /cmd_vel watchdog ---------------------------------------------------------------


def test_the_command_watchdog_stops_the_wheels_when_twists_stop_coming(sim, caplog_info):
    assert EV3Client("127.0.0.1", 1, token=TOKEN).command_timeout == 0.5 == DRIVER_DEFAULTS["cmd_timeout"]
    with EV3Client("127.0.0.1", sim.port, token=TOKEN, command_timeout=0.3) as client:
        assert client.wait_connected(3.0)
        client.set_twist(0.1, 0.0)  # one command, then silence
        assert wait_until(lambda: sim.server.driving, 2.0)
        t0 = time.monotonic()
        assert wait_until(lambda: stopped(sim), 3.0)
        elapsed = time.monotonic() - t0
        assert client.connected.is_set() and client.command == (0.0, 0.0)
    assert 0.2 < elapsed < 1.5  # the timeout, then the ramp down (0.1 m/s at 0.5 m/s^2)
    assert client.command_timeouts == 1 and sim.server.watchdog_trips == 0  # a clean stop, link up
    assert logged(caplog_info, "no new twist command for")


# -- 3. every way the brick program ends stops the motors ------------------------------------

FAKE_MOTOR = """
import os


def _log(line):
    with open(os.environ["FAKE_EV3_LOG"], "a") as f:
        f.write(line + "\\n")


class LargeMotor:
    count_per_rot = 360

    def __init__(self, port):
        self.port, self.position, self.speed = port, 0, 0
        self.polarity, self.stop_action = "normal", "coast"

    def reset(self):
        _log(self.port + " reset")

    def run_forever(self, speed_sp):
        self.speed = speed_sp
        _log(self.port + " run_forever " + str(speed_sp))

    def stop(self):
        self.speed = 0
        _log(self.port + " stop")
"""
FAKE_GYRO = """
class GyroSensor:
    def __init__(self, port):
        raise RuntimeError("no gyro on " + port)
"""


def _brick_folder(tmp_path):
    """The four brick files side by side, a stand-in ev3dev2 beside them, as on the EV3."""
    folder = tmp_path / "robot"
    (folder / "ev3dev2" / "sensor").mkdir(parents=True)
    for m in (P, auth, brick_server, brick):
        shutil.copy(m.__file__, folder)
    (folder / "ev3dev2" / "__init__.py").write_text("")
    (folder / "ev3dev2" / "motor.py").write_text(FAKE_MOTOR)
    (folder / "ev3dev2" / "sensor" / "__init__.py").write_text("")
    (folder / "ev3dev2" / "sensor" / "lego.py").write_text(FAKE_GYRO)
    return folder


def _wait_for_line(stream, text, timeout=10.0):
    """Everything read from the pipe ``stream`` until a line holding ``text`` (unbuffered, bounded)."""
    end, seen = time.monotonic() + timeout, b""
    while time.monotonic() < end:
        if select.select([stream], [], [], 0.1)[0]:
            chunk = os.read(stream.fileno(), 4096)
            if not chunk:
                break
            seen += chunk
            decoded = seen.decode(errors="replace")
            at = decoded.find(text)
            if at >= 0 and "\n" in decoded[at:]:  # the whole line is in
                return decoded
    raise AssertionError(f"no line with {text!r} within {timeout} s:\n" + seen.decode(errors="replace"))


def _listening_port(output):
    line = next(line for line in output.splitlines() if "listening on " in line)
    host, port = line.split("listening on ")[1].split()[0].rsplit(":", 1)
    return host, int(port)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_to_the_brick_program_stops_the_motors_before_it_exits(tmp_path, sig):
    folder = _brick_folder(tmp_path)
    motors, token_path = tmp_path / "motors.log", tmp_path / "brick.token"
    env = {"PATH": "/usr/bin:/bin", "PYTHONNOUSERSITE": "1", "PYTHONPATH": str(folder)}
    env["FAKE_EV3_LOG"] = str(motors)
    proc = subprocess.Popen(
        [sys.executable, "-S", "brick.py", "--port", "0", "--token-file", str(token_path), "--watchdog", "5"],
        cwd=folder, env=env, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        head = _wait_for_line(proc.stderr, "listening on ")
        host, port = _listening_port(head)
        assert host == "127.0.0.1"  # the default bind address
        assert stat.S_IMODE(os.stat(token_path).st_mode) == 0o600
        with EV3Client("127.0.0.1", port, token=auth.read_token(token_path)) as client:
            assert client.wait_connected(5.0)
            assert wait_until(
                lambda: (client.set_twist(0.1, 0.0), "run_forever" in motors.read_text())[1], 5.0
            )
            proc.send_signal(sig)
            assert proc.wait(10.0) == 0
        err = head + proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5.0)
        proc.stderr.close()
    lines = motors.read_text().splitlines()
    started = max(i for i, line in enumerate(lines) if "run_forever" in line)
    assert {"outB stop", "outC stop"} <= set(lines[started + 1 :])  # stopped after the last drive command
    assert lines[-2:] in (["outB stop", "outC stop"], ["outC stop", "outB stop"])
    assert f"stopping on {sig.name}" in err and "brick program stopping: motors stopped" in err


def test_sigterm_to_the_sim_brick_command_stops_its_motors(tmp_path):
    env = dict(os.environ, **{auth.TOKEN_ENV: str(tmp_path / "sim.token")})
    proc = subprocess.Popen(
        [sys.executable, "-m", "lego_slam", "ev3", "sim-brick", "--port", "0", "--duration", "30"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        _, port = _listening_port(_wait_for_line(proc.stdout, "listening on ", timeout=30.0))
        with EV3Client("127.0.0.1", port, token=auth.read_token(tmp_path / "sim.token")) as client:
            assert client.wait_connected(5.0)
            client.set_twist(0.1, 0.0)
            time.sleep(0.3)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(10.0) == 0
        err = proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5.0)
        proc.stdout.close()
        proc.stderr.close()
    assert "brick program stopping: motors stopped" in err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_to_the_laptop_program_stops_the_robot_with_a_goodbye(tmp_path, sig, caplog_info):
    token_path, script, out = tmp_path / "laptop.token", tmp_path / "long.txt", tmp_path / "bag"
    token_path.write_bytes(TOKEN + b"\n")
    script.write_text("20 0.1 0\n")
    with SimBrick(seed=22, watchdog_s=5.0, token=TOKEN) as b:  # the watchdog is no help here
        proc = subprocess.Popen(
            [sys.executable, "-m", "lego_slam", "ev3", "record", "--host", "127.0.0.1", "--port", str(b.port),
             "--token-file", str(token_path), "--script", str(script), "--out", str(out)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )  # fmt: skip
        try:
            assert wait_until(lambda: b.server.driving, 30.0)
            proc.send_signal(sig)
            assert proc.wait(10.0) == 130
            assert wait_until(lambda: stopped(b), 1.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5.0)
            err = proc.stderr.read().decode()
            proc.stderr.close()
    assert err.strip().splitlines()[-1] == "lego-slam ev3: interrupted" and not out.exists()
    assert logged(caplog_info, "said BYE") and b.server.watchdog_trips == 0


def test_an_exception_in_the_brick_loop_stops_the_motors(caplog_info):
    class FailingHardware(SimulatedEV3):
        def read(self, t):
            if self.cmd != (0.0, 0.0):
                raise OSError("motor unplugged")
            return super().read(t)

    hw = FailingHardware()
    server = BrickServer(hw, GEOMETRY, port=0, token=TOKEN)
    hw.drive(300.0, 300.0)
    try:
        with pytest.raises(OSError, match="unplugged"):
            server.serve(duration=2.0)
    finally:
        server.close()
    assert hw.cmd == (0.0, 0.0) and hw.braking
    assert logged(caplog_info, "brick program stopping: motors stopped")


# -- 4. exceptions and link loss on the laptop side ------------------------------------------


def test_an_exception_in_the_program_using_the_client_stops_the_robot(sim):
    with pytest.raises(RuntimeError, match="planner crashed"):
        with EV3Client("127.0.0.1", sim.port, token=TOKEN) as client:
            assert client.wait_connected(3.0)
            assert wait_until(lambda: (client.set_twist(0.1, 0.0), sim.server.driving)[1], 2.0)
            raise RuntimeError("planner crashed")
    assert wait_until(lambda: stopped(sim), 1.0)  # zero command and BYE on the way out


def test_an_exception_in_the_link_thread_stops_the_robot_and_the_thread_lives_on(sim, caplog_info):
    client = EV3Client("127.0.0.1", sim.port, token=TOKEN, reconnect_delay=0.1)
    real = client._next_wheel_command
    calls = []

    def flaky(g):
        calls.append(1)
        if len(calls) == 15:
            raise ZeroDivisionError("a bug in the ramp")
        return real(g)

    client._next_wheel_command = flaky
    try:
        client.start()
        assert client.wait_connected(3.0)
        assert wait_until(lambda: (client.set_twist(0.1, 0.0), sim.server.driving)[1], 2.0)
        assert wait_until(lambda: client.link_drops == 1, 3.0)
        assert wait_until(lambda: not sim.server.driving, 1.0)  # the brick stopped on the BYE
        assert wait_until(lambda: client.connections == 2 and client.connected.is_set(), 3.0)
        assert client._thread.is_alive()
        assert wait_until(lambda: (client.set_twist(0.1, 0.0), sim.server.driving)[1], 2.0)
    finally:
        client.stop()
    assert logged(caplog_info, "failed (ZeroDivisionError: a bug in the ramp)")


def test_a_laptop_that_vanishes_mid_drive_stops_the_robot(sim, caplog_info):
    lap = RawLaptop(sim.port)
    try:
        assert lap.login(TOKEN).type == P.MSG_WELCOME
        lap.sock.sendall(P.encode_cmd(0, 300.0, 300.0))
        assert wait_until(lambda: sim.server.driving, 1.0)
    finally:
        lap.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\1\0\0\0\0\0\0\0")  # reset, no FIN
        lap.close()
    assert wait_until(lambda: stopped(sim), 1.0)
    assert logged(caplog_info, "motors stopped, waiting for a new connection")


# -- 5. malformed payloads --------------------------------------------------------------------


def test_a_malformed_cmd_stops_the_motors_and_the_next_good_one_drives(sim, caplog_info):
    lap = RawLaptop(sim.port)
    try:
        lap.login(TOKEN)
        lap.sock.sendall(P.encode_cmd(0, 300.0, 300.0))
        assert wait_until(lambda: sim.server.driving, 1.0)
        lap.sock.sendall(P.encode(P.MSG_CMD, b"\0" * 4) + P.encode(P.MSG_CMD, P.CMD.pack(1, math.nan, 0.0)))
        assert wait_until(lambda: sim.server.malformed == 2 and not sim.server.driving, 1.0)
        assert sim.server.conn is not None  # the link is still up
        lap.sock.sendall(P.encode_cmd(2, 200.0, 200.0))
        assert wait_until(lambda: sim.server.driving and sim.server.setpoint == (200.0, 200.0), 1.0)
    finally:
        lap.close()
    assert logged(caplog_info, "dropped a malformed CMD frame (CMD payload of 4 bytes, expected 12)")
    assert logged(caplog_info, "set-points must be finite")


def test_malformed_frames_from_the_brick_are_dropped_and_the_link_thread_lives_on(caplog_info):
    got_cmds = []
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    server.settimeout(3.0)
    welcome = dict(GEOMETRY, state_rate_hz=50.0, watchdog_s=0.5, max_wheel_speed=900.0)
    client = EV3Client("127.0.0.1", server.getsockname()[1], token=TOKEN).start()
    try:
        conn, _ = server.accept()
        with conn:
            conn.settimeout(2.0)
            conn.recv(100)  # HELLO
            conn.sendall(P.encode_welcome(welcome))
            assert client.wait_connected(2.0)
            bad = [P.encode(P.MSG_STATE, b"\0" * 5), P.encode(P.MSG_PONG, b"\1"), P.encode(P.MSG_PING, b"")]
            conn.sendall(b"".join(bad))
            time.sleep(0.1)
            conn.sendall(b"".join(P.encode_state(k, 1.0 + k, k, k, 0.0, 0.0, 0, 0, 0) for k in range(3)))
            dec = P.FrameDecoder()
            end = time.monotonic() + 2.0
            while len(got_cmds) < 5 and time.monotonic() < end:
                got_cmds += [f for f in dec.feed(conn.recv(4096)) if f.type == P.MSG_CMD]
            assert wait_until(lambda: len(client._queue) == 3, 2.0)
            assert client._thread.is_alive() and client.connected.is_set() and client.link_drops == 0
    finally:
        client.stop()
        server.close()
    assert client.malformed == 3 and [s.seq for s in client.states()] == [0, 1, 2]
    assert len(got_cmds) >= 5  # the commands (the brick's keepalive) kept flowing
    assert logged(caplog_info, "dropped a malformed STATE frame from the brick (STATE payload of 5 bytes")


# -- 6. the shared token ---------------------------------------------------------------------


def test_the_right_token_is_accepted(sim, caplog_info):
    with EV3Client("127.0.0.1", sim.port, token=TOKEN) as client:
        assert client.wait_connected(3.0)
    assert logged(caplog_info, "authenticated") and sim.server.auth_failures == 0


def test_a_wrong_token_is_refused_and_logged(sim, caplog_info):
    client = EV3Client("127.0.0.1", sim.port, token=b"not the brick's token, 32 bytes!", reconnect_delay=0.1)
    try:
        client.start()
        assert wait_until(lambda: not client._thread.is_alive(), 3.0)
    finally:
        client.stop()
    assert client.connections == 0 and not sim.server.driving and sim.server.auth_failures == 1
    assert client.fatal.startswith("the brick refused this laptop's token")
    assert logged(caplog_info, "refused: wrong token (HMAC mismatch); connection closed")
    lap = RawLaptop(sim.port)  # by hand: the right nonce, a wrong answer
    try:
        lap.hello()
        lap.sock.sendall(P.encode_auth(bytes(32)))
        err = lap.read_until(P.MSG_WELCOME)
        assert err.type == P.MSG_ERROR and P.decode_error(err.payload)[0] == P.ERR_AUTH
        assert lap.sock.recv(100) == b""  # closed
    finally:
        lap.close()


def test_a_laptop_without_the_token_cannot_drive(sim, caplog_info):
    lap = RawLaptop(sim.port)
    try:
        lap.hello()
        lap.sock.sendall(P.encode_cmd(0, 300.0, 300.0))  # skips AUTH
        err = lap.read_until(P.MSG_WELCOME)
    finally:
        lap.close()
    assert err.type == P.MSG_ERROR and P.decode_error(err.payload)[0] == P.ERR_AUTH
    assert not sim.server.driving and sim.hardware.cmd == (0.0, 0.0)
    assert logged(caplog_info, "refused: sent CMD instead of AUTH (no token)")


def test_the_token_file_is_created_once_private_and_read_back(tmp_path, token_file):
    path = tmp_path / "cfg" / "lego-slam" / "ev3.token"
    token, created = auth.load_or_create_token(str(path))
    assert created and len(token) == 64 and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert auth.load_or_create_token(str(path)) == (token, False)  # never overwritten
    assert load_token(path) == token and list(path.parent.iterdir()) == [path]  # no temporary left
    with pytest.raises(ConfigError, match=f"{token_file}: no token file"):
        EV3Client("127.0.0.1", 1)  # the default path (here the test's) is missing
    path.write_text("short\n")
    with pytest.raises(ConfigError, match="the token is 5 characters, at least 16"):
        load_token(path)


def test_the_brick_listens_on_loopback_unless_told_otherwise():
    assert brick.argument_parser().parse_args([]).host == "127.0.0.1"
    server = BrickServer(SimulatedEV3(), GEOMETRY, port=0, token=TOKEN)
    try:
        assert server.listener.getsockname()[0] == "127.0.0.1"
    finally:
        server.close()
    with pytest.raises(ValueError, match="needs the shared token"):
        BrickServer(SimulatedEV3(), GEOMETRY, port=0)
