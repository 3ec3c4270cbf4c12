"""EV3 link: the brick loop's cost against its period, and the command latency against the watchdog.

Run: ``./kit bench -k ev3`` (or ``pytest -s tests/benchmarks/bench_ev3.py``).

Goals:

* one tick of the brick's server loop (read the hardware, pack and send a
  STATE frame) costs less than 1/50 of the 20 ms period on the laptop, so it
  fits on the EV3's ARM9 (roughly 30x slower single-core Python) with room to spare;
* a twist set on the laptop reaches the brick's motors within one command
  period (50 ms) + 25 ms at the 95th percentile, and in under a fifth of the
  0.5 s watchdog timeout (the margin a slow Wi-Fi link has before the brick stops).
"""

from __future__ import annotations

import socket
import time

import numpy as np

from lego_slam.ev3 import protocol as P
from lego_slam.ev3.brick_server import BrickServer
from lego_slam.ev3.client import EV3Client
from lego_slam.ev3.sim_brick import SimBrick


class _Still:
    """Hardware that does nothing: the loop's own cost."""

    def read(self, t):
        return (1000, -1000, 0.0, 0.0, 5, 0, 0)

    def drive(self, left, right):
        pass

    def stop(self):
        pass

    def close(self):
        pass


def test_brick_loop_cost_is_a_small_fraction_of_its_period():
    geom = {"wheel_radius": 0.028, "track_width": 0.125, "ticks_per_rev": 360}
    server = BrickServer(_Still(), geom, "127.0.0.1", 0, rate=50.0)
    lap = socket.create_connection(("127.0.0.1", server.port), timeout=2.0)
    try:
        lap.sendall(P.encode_hello("bench"))
        end = time.monotonic() + 2.0
        while not server.ready and time.monotonic() < end:
            server.poll(0.01)
        assert server.ready
        n = 5000
        c0 = time.process_time()
        for k in range(n):
            server.tick(1000.0 + k * 0.02)
            server.poll(0.0)
            if k % 50 == 0:
                lap.recv(1 << 20)  # keep the socket drained
        per_tick = (time.process_time() - c0) / n
        sent, dropped = server.seq, server.dropped
    finally:
        lap.close()
        server.close()
    assert (sent, dropped) == (n, 0)  # every tick really packed and sent a STATE
    ratio = 0.02 / per_tick
    print(
        f"\nbrick loop: {per_tick * 1e6:.1f} us CPU per tick (tick + poll), period 20 ms: {ratio:.0f}x headroom"
    )
    assert ratio > 50


def test_command_latency_is_well_inside_the_watchdog_timeout():
    delays = []
    with SimBrick(seed=0) as brick:
        hw = brick.server.hw
        applied = []
        orig = hw.drive

        def drive(left, right):
            applied.append((time.monotonic(), left))
            orig(left, right)

        hw.drive = drive
        rng = np.random.default_rng(0)
        with EV3Client("127.0.0.1", brick.port, cmd_rate=20.0) as client:
            assert client.wait_connected(3.0)
            client.set_twist(0.05, 0.0)  # from here on every new target is one ramp step away
            time.sleep(0.3)
            for k in range(1, 41):
                time.sleep(float(rng.uniform(0.05, 0.15)))
                speed = 0.05 + 0.002 * k  # a new target each time, reached in one ramp step
                n0 = len(applied)
                t_set = time.monotonic()
                client.set_twist(speed, 0.0)
                end = t_set + 1.0
                while time.monotonic() < end:
                    new = [a for a in applied[n0:] if abs(a[1] - speed / 0.028 * 180 / np.pi) < 1e-3]
                    if new:
                        delays.append(new[0][0] - t_set)
                        break
                    time.sleep(0.001)
    d = np.array(delays)
    p50, p95 = np.percentile(d, [50, 95])
    print(f"\ncommand latency over loopback: median {p50 * 1e3:.1f} ms, p95 {p95 * 1e3:.1f} ms, "
          f"max {d.max() * 1e3:.1f} ms ({len(d)} commands); cmd period 50 ms, watchdog 500 ms: "
          f"p95 = {p95 / 0.5:.2f} of the watchdog timeout")  # fmt: skip
    assert len(d) == 40
    assert p95 < 0.05 + 0.025 and p95 < 0.5 / 5
