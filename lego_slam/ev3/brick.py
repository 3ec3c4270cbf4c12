# ruff: noqa: UP031, UP032
# This file runs ON the EV3 brick (ev3dev-stretch: Python 3.5, python-ev3dev2): no f-strings,
# no ``from __future__ import annotations``, no dataclasses, standard library + ev3dev2 only.
"""The brick program: stream encoders and gyro to the laptop, drive the wheels, stop when alone.

Copy it with ``protocol.py``, ``auth.py`` and ``brick_server.py`` to the brick
and start it there (``docs/robot.md``)::

    scp $(lego-slam ev3 files) robot@ev3dev.local:
    ssh robot@ev3dev.local python3 brick.py --host 0.0.0.0 --wheel-radius 0.028 --track-width 0.125

It listens on 127.0.0.1 unless ``--host`` says otherwise, and accepts a laptop
only with the shared token (``--token-file``, created on the first run).

:class:`EV3Hardware` talks to the two large motors and the gyro through
``ev3dev2`` (imported only there, so this module imports anywhere);
:func:`main` serves it with :class:`brick_server.BrickServer` (the loop,
the watchdog and the command limits) until Ctrl-C, SIGTERM or SIGHUP, and
stops the motors on every way out.
"""

import argparse
import logging
import signal
import socket

try:  # inside the kit
    from . import auth
    from . import protocol as P
    from .brick_server import BrickServer, Watchdog, check_limit, limit_command
except (ImportError, SystemError):  # on the brick: the four files side by side
    # (Python 3.5 raises SystemError for a relative import in a script)
    import auth  # type: ignore[no-redef]
    import protocol as P  # type: ignore[no-redef]
    from brick_server import BrickServer, Watchdog, check_limit, limit_command  # type: ignore[no-redef]

__all__ = ["BrickServer", "EV3Hardware", "Watchdog", "check_limit", "limit_command", "main"]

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


class BrickStop(Exception):
    """A signal (SIGTERM, SIGHUP) asked the brick program to end."""


def _raise_stop(signum, frame):
    raise BrickStop(signum)


def positive_number(text):
    """argparse type: a positive finite number (anything else: exit 2 naming the option)."""
    try:
        return check_limit("value", text)
    except ValueError:
        raise argparse.ArgumentTypeError("must be a positive finite number, got %r" % text) from None


def tcp_port(text):
    """argparse type: a TCP port 0..65535."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError("must be a TCP port 0..65535, got %r" % text)
    return port


def argument_parser():
    """The options of the brick program (every limit must be a positive finite number)."""
    ap = argparse.ArgumentParser(
        description="lego-slam EV3 brick program (protocol v%d)" % P.PROTOCOL_VERSION
    )
    ap.add_argument(
        "--host", default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: only through an ssh tunnel; "
        "0.0.0.0 or the brick's Wi-Fi address to accept the laptop directly)",
    )  # fmt: skip
    ap.add_argument("--port", type=tcp_port, default=P.DEFAULT_PORT, help="TCP port (default %(default)s)")
    ap.add_argument("--token-file", default=None, help="the shared token (default %s)" % _token_default())
    ap.add_argument("--wheel-radius", type=positive_number, default=0.028, help="nominal wheel radius, m")
    ap.add_argument("--track-width", type=positive_number, default=0.125, help="nominal track width, m")
    ap.add_argument("--rate", type=positive_number, default=50.0, help="STATE frames per second")
    ap.add_argument(
        "--watchdog", type=positive_number, default=0.5, help="stop the motors after this silence, s"
    )
    ap.add_argument("--max-speed", type=positive_number, default=900.0, help="wheel speed limit, deg/s")
    ap.add_argument("--left-port", default="outB")
    ap.add_argument("--right-port", default="outC")
    ap.add_argument("--gyro-port", default="in2")
    ap.add_argument("--inverted", action="store_true", help="motors mounted backwards")
    return ap


def _token_default():
    return "$%s or ~/.config/lego-slam/ev3.token, created on the first run" % auth.TOKEN_ENV


def main(argv=None):
    """Entry point on the brick: ``python3 brick.py [options]`` (``--help``).

    Every way it ends stops the motors: Ctrl-C (SIGINT), SIGTERM, SIGHUP (the
    ssh session closed), an exception, a bad option (the motors never started).
    """
    ap = argument_parser()
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    token_path = args.token_file or auth.default_token_path()
    try:
        token, created = auth.load_or_create_token(token_path)
    except auth.TokenError as exc:
        ap.error(str(exc))
    LOG.info(
        "%s token file %s%s", "created the" if created else "using the", token_path,
        " (copy it to the laptop, docs/robot.md)" if created else "",
    )  # fmt: skip
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _raise_stop)
    hw = server = None
    code = 0
    try:
        hw = EV3Hardware(args.left_port, args.right_port, args.gyro_port, args.inverted)
        geometry = {
            "wheel_radius": args.wheel_radius,
            "track_width": args.track_width,
            "ticks_per_rev": hw.ticks_per_rev,
        }
        server = BrickServer(
            hw, geometry, args.host, args.port, rate=args.rate, watchdog_s=args.watchdog,
            max_wheel_speed=args.max_speed, name=socket.gethostname(), token=token,
        )  # fmt: skip
        LOG.info("listening on %s:%d (protocol v%d)", args.host, server.port, P.PROTOCOL_VERSION)
        server.serve()
    except KeyboardInterrupt:
        LOG.info("stopping on SIGINT")
    except BrickStop as exc:
        LOG.info("stopping on %s", signal.Signals(exc.args[0]).name)
    except Exception as exc:  # whatever went wrong, the motors stop below
        LOG.exception("brick program failed: %s", exc)
        code = 1
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # no second signal stops the cleanup
            signal.signal(sig, signal.SIG_IGN)
        if server is not None:
            server.close()
        elif hw is not None:
            hw.stop()
            LOG.info("motors stopped")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
