# ruff: noqa: UP031, UP032
# This file runs ON the EV3 brick (ev3dev-stretch: Python 3.5, python-ev3dev2): no f-strings,
# no ``from __future__ import annotations``, no dataclasses, standard library + ev3dev2 only.
"""The brick program: stream encoders and gyro to the laptop, drive the wheels, stop when alone.

Copy it with ``protocol.py`` and ``brick_server.py`` to the brick and start it
there (``docs/robot.md``)::

    scp $(lego-slam ev3 files) robot@ev3dev.local:
    ssh robot@ev3dev.local python3 brick.py --wheel-radius 0.028 --track-width 0.125

:class:`EV3Hardware` talks to the two large motors and the gyro through
``ev3dev2`` (imported only there, so this module imports anywhere);
:func:`main` serves it with :class:`brick_server.BrickServer` (the loop,
the watchdog and the command limits) until Ctrl-C, and stops the motors on
the way out.
"""

import argparse
import logging
import socket

try:  # inside the kit
    from . import protocol as P
    from .brick_server import BrickServer, Watchdog, limit_command
except (ImportError, SystemError):  # on the brick: the three files side by side
    # (Python 3.5 raises SystemError for a relative import in a script)
    import protocol as P  # type: ignore[no-redef]
    from brick_server import BrickServer, Watchdog, limit_command  # type: ignore[no-redef]

__all__ = ["BrickServer", "EV3Hardware", "Watchdog", "limit_command", "main"]

LOG = logging.getLogger("lego_slam.ev3.brick")


class EV3Hardware:
    """The real robot through ``python-ev3dev2``: two large motors and the gyro."""

    def __init__(self, left_port="outB", right_port="outC", gyro_port="in2", inverted=False):
        from ev3dev2.motor import LargeMotor  # only on the brick

        self.left = LargeMotor(left_port)
        self.right = LargeMotor(right_port)
        for m in (self.left, self.right):
            m.reset()  # position 0, motor stopped
            if inverted:
                m.polarity = "inversed"
            m.stop_action = "brake"
        self.ticks_per_rev = self.left.count_per_rot
        self.gyro = None
        try:
            from ev3dev2.sensor.lego import GyroSensor  # only on the brick

            self.gyro = GyroSensor(gyro_port)
            self.gyro.mode = "GYRO-G&A"  # angle and rate in one read
        except Exception as exc:  # DeviceNotConnected and friends: drive without the gyro
            LOG.warning("no gyro on %s (%s): STATE frames carry FLAG_NO_GYRO", gyro_port, exc)

    def read(self, t):
        flags = 0
        angle = rate = 0
        if self.gyro is not None:
            angle, rate = self.gyro.angle_and_rate
        else:
            flags |= P.FLAG_NO_GYRO
        return (
            self.left.position,
            self.right.position,
            float(self.left.speed),
            float(self.right.speed),
            angle,
            rate,
            flags,
        )

    def drive(self, left, right):
        if left == 0.0 and right == 0.0:  # hold still with the brake, without the speed regulator
            self.stop()
            return
        self.left.run_forever(speed_sp=int(round(left)))
        self.right.run_forever(speed_sp=int(round(right)))

    def stop(self):
        self.left.stop()
        self.right.stop()

    def close(self):
        self.stop()


def main(argv=None):
    """Entry point on the brick: ``python3 brick.py [options]`` (``--help``)."""
    ap = argparse.ArgumentParser(
        description="lego-slam EV3 brick program (protocol v%d)" % P.PROTOCOL_VERSION
    )
    ap.add_argument("--host", default="0.0.0.0", help="address to listen on (default all)")
    ap.add_argument("--port", type=int, default=P.DEFAULT_PORT, help="TCP port (default %(default)s)")
    ap.add_argument("--wheel-radius", type=float, default=0.028, help="nominal wheel radius, m")
    ap.add_argument("--track-width", type=float, default=0.125, help="nominal track width, m")
    ap.add_argument("--rate", type=float, default=50.0, help="STATE frames per second")
    ap.add_argument("--watchdog", type=float, default=0.5, help="stop the motors after this silence, s")
    ap.add_argument("--max-speed", type=float, default=900.0, help="wheel speed limit, deg/s")
    ap.add_argument("--left-port", default="outB")
    ap.add_argument("--right-port", default="outC")
    ap.add_argument("--gyro-port", default="in2")
    ap.add_argument("--inverted", action="store_true", help="motors mounted backwards")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    hw = EV3Hardware(args.left_port, args.right_port, args.gyro_port, args.inverted)
    geometry = {
        "wheel_radius": args.wheel_radius,
        "track_width": args.track_width,
        "ticks_per_rev": hw.ticks_per_rev,
    }
    server = BrickServer(
        hw, geometry, args.host, args.port, rate=args.rate, watchdog_s=args.watchdog,
        max_wheel_speed=args.max_speed, name=socket.gethostname(),
    )  # fmt: skip
    LOG.info("listening on %s:%d (protocol v%d)", args.host, server.port, P.PROTOCOL_VERSION)
    try:
        server.serve()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
