"""The laptop ↔ brick link over loopback: driving, and every failure ending in a log line and a safe state."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import numpy as np
import pytest
from helpers import EV3_WELCOME, logged, wait_until

from lego_slam.ev3 import auth
from lego_slam.ev3 import protocol as P
from lego_slam.ev3.client import EV3Client, Limits
from lego_slam.ev3.convert import StateConverter
from lego_slam.ev3.linkproxy import LinkProxy
from lego_slam.ev3.sim_brick import SimBrick
from lego_slam.sim.params import RobotParams
from lego_slam.sim.robot import driver_odometry

#: the token of the hand-made bricks below (they never check it)
FAKE_TOKEN = b"f" * 32


class RawLaptop:
    """A hand-made laptop: a socket speaking (or not) the protocol."""

    def __init__(self, port, rcvbuf=None):
        self.sock = socket.socket()
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(2.0)
        self.sock.connect(("127.0.0.1", port))
        self.dec = P.FrameDecoder()

    def handshake(self, token):
        self.sock.sendall(P.encode_hello("raw"))
        challenge = self.read_until(P.MSG_CHALLENGE)
        self.sock.sendall(P.encode_auth(auth.response(token, P.decode_challenge(challenge.payload))))
        return self.read_until(P.MSG_WELCOME)

    def read_until(self, type_, timeout=2.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            data = self.sock.recv(4096)
            if not data:
                return None
            for f in self.dec.feed(data):
                if f.type == type_:
                    return f
        return None

    def read_to_eof(self, timeout=3.0):
        frames, end = [], time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                data = self.sock.recv(4096)
            except (ConnectionResetError, TimeoutError):
                break
            if not data:
                return frames
            frames += self.dec.feed(data)
        raise AssertionError("the brick did not close the connection")

    def close(self):
        self.sock.close()


@pytest.fixture
def brick():
    b = SimBrick(seed=4, watchdog_s=0.3, frame_timeout=0.3).start()
    try:
        yield b
    finally:
        b.stop()


@pytest.mark.slow
def test_client_drives_the_simulated_brick_and_its_odometry_is_the_simulators(brick, caplog_info):
    robot = RobotParams()
    client = EV3Client(
        "127.0.0.1",
        brick.port,
        limits=Limits(accel=robot.accel, turn_accel=robot.turn_accel),
        token=brick.token,
    )
    conv, samples = None, []
    try:
        client.start()
        assert client.wait_connected(3.0)
        conv = StateConverter(client.geometry)
        for v, w in ((0.12, 0.0), (0.05, 0.6), (0.0, 0.0)):  # one second each
            t_stop = time.monotonic() + 1.0
            while time.monotonic() < t_stop:
                client.set_twist(v, w)  # held: the command watchdog sees a live teleop
                samples += [conv.update(s) for s in client.states()]
                time.sleep(0.02)
        assert wait_until(
            lambda: not brick.server.driving and np.all(brick.hardware.wheel_speeds() == 0), 2.0
        )
        time.sleep(0.1)
        samples += [conv.update(s) for s in client.states()]
    finally:
        client.stop()
    assert logged(caplog_info, "connected to brick 'sim-ev3'")
    assert client.link_drops == 0 and client.dropped_states == 0
    sent = np.array([s[:4] for s in brick.states], dtype=float)
    n = len(samples)
    assert n > 100 and 0 <= len(sent) - n <= 3  # the last few may still be in flight at stop()
    sent = sent[:n]
    np.testing.assert_allclose([s.joint_positions for s in samples], sent[:, 2:4] * np.pi / 180, atol=1e-12)
    # the simulator's own dead reckoning of the counts the brick sent
    ref, _ = driver_odometry(sent[:, 1], sent[:, 2:4].astype(int), robot)
    got = np.array([s.pose for s in samples])
    np.testing.assert_allclose(got, ref, atol=1e-9)
    assert 0.15 < got[-1, 0] < 0.2 and 0.4 < got[-1, 2] < 0.7
    # and it tracks the true motion up to the drift of the wrong nominal geometry
    truth = brick.hardware.drive_log().poses[-1]
    assert np.linalg.norm(got[-1, :2] - truth[:2]) < 0.01
    assert np.all(np.diff([s.stamp for s in samples]) > 0)


def test_garbage_bytes_stop_the_motors_and_close_the_link(brick, caplog_info):
    lap = RawLaptop(brick.port)
    try:
        lap.handshake(brick.token)
        lap.sock.sendall(P.encode_cmd(0, 300.0, 300.0))
        assert wait_until(lambda: brick.server.driving, 1.0)
        lap.sock.sendall(b"GET / HTTP/1.1\r\nHost: ev3\r\n\r\n")
        frames = lap.read_to_eof()
    finally:
        lap.close()
    assert [P.decode_error(f.payload)[0] for f in frames if f.type == P.MSG_ERROR] == [P.ERR_BAD_FRAME]
    assert logged(caplog_info, "protocol error: bad magic b'GE'")
    assert logged(caplog_info, "motors stopped, waiting for a new connection")
    assert not brick.server.driving and brick.hardware.cmd == (0.0, 0.0)


def test_a_half_sent_frame_times_out_and_stops_the_motors(caplog_info):
    with SimBrick(seed=5, watchdog_s=2.0, frame_timeout=0.3) as brick:
        lap = RawLaptop(brick.port)
        try:
            lap.handshake(brick.token)
            lap.sock.sendall(P.encode_cmd(0, 300.0, 300.0) + P.encode_cmd(1, 300.0, 300.0)[:9])
            t0 = time.monotonic()
            frames = lap.read_to_eof()
            elapsed = time.monotonic() - t0
        finally:
            lap.close()
        assert 0.25 < elapsed < 1.0  # the frame timeout, well before the 2 s watchdog
        assert [P.decode_error(f.payload)[0] for f in frames if f.type == P.MSG_ERROR] == [P.ERR_TIMEOUT]
        assert logged(caplog_info, "half-sent frame: 9 bytes of an incomplete frame")
        assert not brick.server.driving and brick.server.watchdog_trips == 0


def test_a_laptop_of_another_protocol_version_is_refused_with_the_reason(brick, caplog_info):
    lap = RawLaptop(brick.port)
    try:
        lap.sock.sendall(P.encode_hello("future laptop", version=3))
        frames = lap.read_to_eof()
    finally:
        lap.close()
    [err] = frames
    assert P.decode_error(err.payload) == (P.ERR_VERSION, "brick speaks protocol v2, laptop v3")
    assert logged(caplog_info, "wrong protocol version: laptop speaks v3, brick speaks v2")


#: the robot geometry the hand-made bricks below announce in their WELCOME
GEOM = EV3_WELCOME


@contextlib.contextmanager
def fake_brick(serve, backlog=1):
    """A loopback listening socket answered by ``serve(server)`` on a thread; yields its port.

    On exit the socket is closed (ending a ``serve`` blocked in ``accept``) and the thread joined.
    """
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(backlog)
    t = threading.Thread(target=serve, args=(server,), daemon=True)
    t.start()
    try:
        yield server.getsockname()[1]
    finally:
        server.close()
        t.join(5.0)


def test_the_client_gives_up_on_a_brick_of_another_version(caplog_info):
    def old_brick(server):
        conn, _ = server.accept()
        with conn:
            conn.recv(100)
            conn.sendall(P.encode_welcome(GEOM, version=7))
            conn.settimeout(2.0)
            try:
                conn.recv(100)
            except OSError:
                pass

    with fake_brick(old_brick) as port:
        client = EV3Client("127.0.0.1", port, reconnect_delay=0.1, token=FAKE_TOKEN).start()
        try:
            assert wait_until(lambda: not client._thread.is_alive(), 3.0)
        finally:
            client.stop()
    assert client.fatal.startswith("protocol version mismatch: brick speaks v7, this laptop v2")
    assert client.connections == 0 and not client.connected.is_set()
    assert logged(caplog_info, "giving up on the brick")


def test_a_brick_that_sends_garbage_is_dropped_and_called_again(caplog_info):
    calls = []

    def bad_brick(server):
        server.settimeout(3.0)
        for _ in range(2):  # answer twice, with garbage after the WELCOME
            try:
                conn, _ = server.accept()
            except OSError:
                return
            with conn:
                conn.recv(100)
                calls.append(time.monotonic())
                conn.sendall(P.encode_welcome(GEOM))
                time.sleep(0.1)  # the client is streaming commands by now
                conn.sendall(b"\x00\xffnot a frame")
                conn.settimeout(1.0)
                try:
                    while conn.recv(100):
                        pass
                except OSError:
                    pass

    with fake_brick(bad_brick, backlog=2) as port:
        client = EV3Client("127.0.0.1", port, reconnect_delay=0.1, token=FAKE_TOKEN).start()
        try:
            assert wait_until(lambda: client.link_drops >= 2, 4.0)
        finally:
            client.stop()
    assert len(calls) == 2 and client.fatal is None and client.command == (0.0, 0.0)
    assert logged(caplog_info, "lost: protocol error: bad magic b'\\x00\\xff' at stream byte 55")


def test_a_brick_that_stops_answering_is_reported_and_its_watchdog_stops_the_wheels(brick, caplog_info):
    with LinkProxy(brick.port) as proxy:
        client = EV3Client(
            "127.0.0.1",
            proxy.port,
            silence_timeout=0.4,
            reconnect_delay=0.1,
            command_timeout=5.0,
            token=brick.token,
        )
        try:
            client.start()
            assert client.wait_connected(3.0)
            client.set_twist(0.15, 0.0)
            assert wait_until(lambda: brick.hardware.v > 0.14, 2.0)
            proxy.freeze()  # the Wi-Fi drops: silence both ways
            assert wait_until(lambda: brick.server.watchdog_trips == 1, 2.0)
            assert wait_until(lambda: np.all(brick.hardware.wheel_speeds() == 0), 1.0)
            assert wait_until(lambda: client.link_drops == 1, 2.0)
            assert client.command == (0.0, 0.0)  # the laptop forgets the command too
            proxy.thaw()  # the link is back: the client calls again, the brick replaces the stale link
            assert wait_until(lambda: client.connections == 2 and client.connected.is_set(), 3.0)
        finally:
            client.stop()
    # on the brick's clock: the trip came right after the 0.3 s timeout (the 50 Hz loop checks every 20 ms),
    # and the wheels stood still within the braking time (0.15 m/s at 4 x 0.4 m/s^2: 0.094 s) after it
    t_trip, t_last = brick.server.last_trip
    assert 0.3 < t_trip - t_last <= 0.3 + 0.06  # unloaded: within one 20 ms tick; allow three
    log = brick.hardware.drive_log()
    t = log.t + brick.hardware.t0
    moving = np.any(log.wheel_speeds != 0, axis=1) & (t < t_trip + 1.0)
    t_still = t[np.flatnonzero(moving)[-1] + 1]
    assert t_trip < t_still <= t_trip + 0.1
    assert logged(caplog_info, "watchdog: no frame from the laptop for")
    assert logged(caplog_info, "brick silent for")
    assert logged(caplog_info, "replaced by 127.0.0.1")
    assert brick.server.connections == 2


def test_reconnect_after_the_brick_program_restarts(caplog_info):
    b1 = SimBrick(seed=6).start()
    port = b1.port
    client = EV3Client("127.0.0.1", port, reconnect_delay=0.1, token=b1.token)
    b2 = None
    try:
        client.start()
        assert client.wait_connected(3.0)
        s1 = client.geometry["session"]
        b1.stop()  # says BYE
        assert wait_until(lambda: client.link_drops == 1, 2.0)
        b2 = SimBrick(seed=7, port=port, token=b1.token).start()
        assert wait_until(lambda: client.connections == 2 and client.connected.is_set(), 3.0)
        assert client.geometry["session"] != s1
        assert wait_until(lambda: len(b2.states) > 5, 2.0)
    finally:
        client.stop()
        if b2 is not None:
            b2.stop()
        else:
            b1.stop()
    assert logged(caplog_info, "brick said BYE (brick program stopped)")


def test_a_second_laptop_is_refused_while_the_first_is_alive(brick, caplog_info):
    with EV3Client("127.0.0.1", brick.port, token=brick.token) as first:
        assert first.wait_connected(3.0)
        lap = RawLaptop(brick.port)
        try:
            frames = lap.read_to_eof()
        finally:
            lap.close()
        assert first.connected.is_set()
    assert P.decode_error(frames[0].payload) == (P.ERR_BUSY, "another laptop is connected")
    assert logged(caplog_info, "is already connected")


def test_a_slow_consumer_loses_samples_not_commands(brick, caplog_info):
    with EV3Client("127.0.0.1", brick.port, queue_size=10, command_timeout=5.0, token=brick.token) as client:
        assert client.wait_connected(3.0)
        client.set_twist(0.1, 0.0)
        time.sleep(0.8)  # nobody drains the queue: 40 states at 50 Hz
        assert logged(caplog_info, "state consumer too slow")
        got = client.states()
        assert len(got) == 10 and client.dropped_states > 20
        assert logged(caplog_info, "state consumer caught up")
        assert brick.server.watchdog_trips == 0 and brick.server.driving  # commands kept flowing
        # the encoders are absolute: the newest state still tells where the wheels are
        assert got[-1].ticks[0] == brick.states[-1][2] or got[-1].seq >= brick.states[-1][0] - 2


def test_a_laptop_that_stops_reading_does_not_block_the_brick(caplog_info):
    with SimBrick(seed=8, rate=250.0, out_limit=256, sndbuf=4096, watchdog_s=0.5) as brick:
        lap = RawLaptop(brick.port, rcvbuf=2048)
        try:
            lap.handshake(brick.token)
            t_end = time.monotonic() + 5.0
            while brick.server.dropped == 0 and time.monotonic() < t_end:
                lap.sock.sendall(P.encode_ping(0, 0.0))  # alive, but not reading
                time.sleep(0.1)
            assert brick.server.dropped > 0
            assert logged(caplog_info, "is not reading: dropping STATE frames")
            ticks_before = brick.hardware.n
            time.sleep(0.2)
            assert brick.hardware.n > ticks_before  # the brick loop kept running
            lap.sock.settimeout(0.2)
            end = time.monotonic() + 3.0
            while not logged(caplog_info, "reads again after") and time.monotonic() < end:
                try:
                    lap.sock.recv(65536)
                except TimeoutError:
                    pass
                lap.sock.sendall(P.encode_ping(0, 0.0))
        finally:
            lap.close()
        assert logged(caplog_info, "reads again after")
