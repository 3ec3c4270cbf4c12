"""``lego-slam ev3``: the robot side — simulated brick, ROS 2 driver, recordings, brick program files.

::

    lego-slam ev3 files                          # the four files to copy to the brick
    lego-slam ev3 sim-brick [--port 8757]        # a simulated EV3 on 127.0.0.1 (Ctrl-C stops it)
    lego-slam ev3 drive --host ev3dev.local      # the lego_driver ROS 2 node (needs rclpy)
    lego-slam ev3 record --sim --out BAG         # scripted drive through the driver chain → bag
    lego-slam ev3 record --host ev3dev.local --out BAG --script square.txt

Every action that moves a robot ends cleanly on Ctrl-C, SIGTERM and SIGHUP
(the motors stop, exit code 130); every limit must be a positive finite number
(exit 2 otherwise).  The brick and the laptop share a token
(``--token-file``, default ``~/.config/lego-slam/ev3.token``, see ``docs/robot.md``).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import logging
import shlex
import signal
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

from ..core.errors import ConfigError, LegoSlamError
from ..ev3 import auth, brick, brick_server, protocol
from ..ev3.client import load_token
from ..ev3.protocol import DEFAULT_PORT
from ..ev3.record import DEFAULT_SCRIPT, parse_script, record_brick, record_sim
from ..ev3.sim_brick import SimBrick
from ..sim.world import load_world
from ._checks import at_least, non_negative, positive

COMMAND = "ev3"
HELP = "the EV3 robot: simulated brick, lego_driver ROS 2 node, recordings through the driver"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="ev3_command", metavar="ACTION", required=True)

    def action(name: str, text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=text, description=text)

    action(
        "files",
        "print the paths of protocol.py, auth.py, brick_server.py and brick.py (scp them to the brick)",
    )
    token_help = "the shared token file (default: $LEGO_SLAM_EV3_TOKEN_FILE or ~/.config/lego-slam/ev3.token)"

    p = action("sim-brick", "run a simulated EV3 brick on this machine (the kit's robot model)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help="TCP port, 0: any free one (default %(default)s)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the slip and gyro noise, >= 0")
    p.add_argument("--rate", type=float, default=50.0, help="STATE frames per second (default 50)")
    p.add_argument("--watchdog", type=float, default=0.5, help="motors stop after this silence, s")
    p.add_argument("--max-speed", type=float, default=900.0, help="wheel speed limit, deg/s (default 900)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--token-file", default=None, help=token_help + "; created if missing")

    p = action("drive", "run the lego_driver ROS 2 node (/cmd_vel in; /odom, /joint_states, /imu out)")
    p.add_argument("--host", default="ev3dev.local", help="the brick's address (default ev3dev.local)")
    p.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help="the brick's TCP port (default %(default)s)"
    )
    p.add_argument(
        "-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
        help="ROS parameter of lego_driver (repeatable), e.g. -p max_speed:=0.2",
    )  # fmt: skip
    p.add_argument("--token-file", default=None, help=token_help)

    p = action("record", "drive a script through the driver chain and write a ROS 2 bag")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--sim", action="store_true", help="start a simulated brick (adds /scan and /ground_truth)"
    )
    where.add_argument("--host", help="record from the brick at this address")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help="the brick's TCP port with --host")
    p.add_argument("--token-file", default=None, help=token_help + " (with --host)")
    p.add_argument("--out", required=True, help="output bag folder (truth.yaml inside with --sim)")
    p.add_argument(
        "--script", default=None, help="text file of 'duration v w' lines (default: a 0.5 m square)"
    )
    p.add_argument("--world", default=None, help="world YAML for --sim (default data/worlds/room.yaml)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random process of --sim, >= 0")
    p.add_argument("--no-scan", action="store_true", help="leave out the simulated /scan")
    p.add_argument(
        "--storage", default="mcap", choices=["mcap", "sqlite3"], help="bag storage (default mcap)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")


def _check_port(args: argparse.Namespace) -> None:
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be a TCP port 0..65535, got {args.port}")


def run(args: argparse.Namespace) -> int:
    action = {"files": _files, "sim-brick": _sim_brick, "drive": _drive, "record": _record}[args.ev3_command]
    with _signals_interrupt():
        return action(args)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # the finally blocks stop the motors; the CLI exits 130


@contextlib.contextmanager
def _signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP end the action like Ctrl-C (only in the main thread, where signals land)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _files(args: argparse.Namespace) -> int:
    print(protocol.__file__, auth.__file__, brick_server.__file__, brick.__file__)
    return 0


def _brick_token(path: str | None) -> tuple[bytes, str]:
    where = path or auth.default_token_path()
    try:
        token, created = auth.load_or_create_token(where)
    except auth.TokenError as exc:
        raise ConfigError(str(exc)) from None
    return token, ("created " if created else "") + where


def _sim_brick(args: argparse.Namespace) -> int:
    _check_port(args)
    at_least("--seed", args.seed, 0)
    positive("--rate", args.rate, allow_inf=False)
    positive("--watchdog", args.watchdog, allow_inf=False)
    positive("--max-speed", args.max_speed, allow_inf=False)
    non_negative("--duration", args.duration)
    token, where = _brick_token(args.token_file)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    try:
        sim = SimBrick(
            seed=args.seed, host=args.host, port=args.port, rate=args.rate, watchdog_s=args.watchdog,
            max_wheel_speed=args.max_speed, token=token,
        )  # fmt: skip
    except (OSError, OverflowError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        if isinstance(exc, socket.gaierror):
            hint = "check --host"
        elif getattr(exc, "errno", None) == errno.EADDRINUSE:
            hint = "is another sim-brick running? try --port"
        else:
            hint = "try another --port or --host"
        raise LegoSlamError(f"{args.host}:{args.port}: cannot listen ({why}); {hint}") from None
    print(
        f"simulated EV3 brick listening on {args.host}:{sim.server.port} (token file {where}; Ctrl-C stops it)",
        flush=True,
    )
    done = threading.Event()
    sim.start()
    try:
        done.wait(args.duration)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM, SIGHUP: the way to stop it
        print("simulated EV3 brick stopping", flush=True)
    finally:
        sim.stop()  # motors stopped, BYE sent
    return 0


def _drive(args: argparse.Namespace) -> int:
    from ..ev3.driver_node import main  # optional ROS 2 extra

    _check_port(args)
    ros_args = ["lego_driver", "--ros-args", "-p", f"host:={args.host}", "-p", f"port:={args.port}"]
    if args.token_file:
        load_token(args.token_file)  # a missing token file: one line now, not after ROS started
        ros_args += ["-p", f"token_file:={args.token_file}"]
    for p in args.param:
        ros_args += ["-p", p]
    return main(ros_args)


def _record(args: argparse.Namespace) -> int:
    _check_port(args)
    at_least("--seed", args.seed, 0)
    if args.script:
        path = Path(args.script)
        try:
            text = path.read_text()
        except OSError as exc:
            raise LegoSlamError(f"{path}: cannot read the script ({exc.strerror or exc})") from None
        segments = parse_script(text, str(path))
    else:
        segments = parse_script(DEFAULT_SCRIPT, "the default script")
    if args.sim:
        world = None
        if args.world:
            world = load_world(args.world)
        parts = ["lego-slam", "ev3", "record", "--sim", "--out", str(args.out), "--seed", str(args.seed)]
        parts += ["--script", args.script] if args.script else []
        parts += ["--world", args.world] if args.world else []
        parts += ["--no-scan"] if args.no_scan else []
        out, drive = record_sim(
            args.out, segments, world=world, seed=args.seed, storage=args.storage, scans=not args.no_scan,
            command=" ".join(shlex.quote(p) for p in parts),
        )  # fmt: skip
    else:
        token = load_token(args.token_file)
        out, drive = record_brick(args.out, args.host, args.port, segments, storage=args.storage, token=token)
    if not args.quiet:
        dur = drive.samples[-1].stamp - drive.samples[0].stamp
        print(
            f"wrote {out}: {dur:.1f} s, {len(drive.states)} brick states, link drops {drive.client['link_drops']}"
        )
    return 0
