"""``lego-slam ev3``: files, sim-brick, drive and record from the command line."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import wait_until

from lego_slam.cli import main as cli_main
from lego_slam.ev3.client import EV3Client


def test_files_lists_the_four_brick_files(capsys):
    assert cli_main(["ev3", "files"]) == 0
    paths = [Path(p) for p in capsys.readouterr().out.split()]
    assert [p.name for p in paths] == ["protocol.py", "auth.py", "brick_server.py", "brick.py"]
    assert all(p.is_file() for p in paths)


@pytest.mark.slow
def test_sim_brick_serves_a_client_for_its_duration(capsys, token_file):
    import socket

    with socket.socket() as s:  # a free port for the command line
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rc = []
    th = threading.Thread(
        target=lambda: rc.append(cli_main(["ev3", "sim-brick", "--port", str(port), "--duration", "2"]))
    )
    th.start()
    try:
        assert wait_until(token_file.exists, 3.0)  # created by sim-brick, read by the client
        with EV3Client("127.0.0.1", port, reconnect_delay=0.1, command_timeout=5.0) as client:
            assert client.wait_connected(3.0)
            client.set_twist(0.1, 0.0)
            time.sleep(0.5)
            states = client.states()
    finally:
        th.join(5.0)
    assert rc == [0] and client.geometry["name"] == "sim-ev3"
    assert len(states) > 15 and states[-1].ticks[0] > states[0].ticks[0]
    assert f"listening on 127.0.0.1:{port}" in capsys.readouterr().out


def test_cli_reports_a_bad_script_in_one_line(tmp_path, capsys):
    script = tmp_path / "bad.txt"
    script.write_text("1 0.1\n")
    assert cli_main(["ev3", "record", "--sim", "--out", str(tmp_path / "o"), "--script", str(script)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"lego-slam ev3: error: {script}:1: expected 'duration v w' (three numbers), got '1 0.1'"]
    assert not (tmp_path / "o").exists()


def test_cli_drive_without_rclpy_is_one_line_not_a_traceback(monkeypatch, capsys):

    monkeypatch.setitem(sys.modules, "rclpy", None)
    assert cli_main(["ev3", "drive", "--host", "127.0.0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lego-slam ev3: error: lego_driver needs rclpy")


def test_sim_brick_on_a_port_in_use_is_one_line(capsys):
    import socket

    with socket.socket() as s:  # another program listening on the port
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert cli_main(["ev3", "sim-brick", "--port", str(port), "--duration", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"lego-slam ev3: error: 127.0.0.1:{port}: cannot listen (Address already in use); "
        "is another sim-brick running? try --port"
    ]


def test_ev3_out_of_range_values_are_one_line(tmp_path, capsys):
    for argv, message in (
        (["sim-brick", "--port", "99999"], "--port must be a TCP port 0..65535, got 99999"),
        (["sim-brick", "--seed", "-1"], "--seed must be at least 0, got -1"),
        (["sim-brick", "--rate", "0"], "--rate must be a finite positive number, got 0"),
        (["record", "--sim", "--seed", "-2", "--out", str(tmp_path / "o")], "--seed must be at least 0, got -2"),
        (["record", "--host", "h", "--port", "-1", "--out", str(tmp_path / "o")], "--port must be a TCP port 0..65535, got -1"),
    ):  # fmt: skip
        assert cli_main(["ev3", *argv]) == 2
        assert capsys.readouterr().err.strip().splitlines() == [f"lego-slam ev3: error: {message}"]
    assert not (tmp_path / "o").exists()


def test_every_ev3_action_has_a_description(capsys):
    for action in ("files", "sim-brick", "drive", "record"):
        try:  # argparse's exit, or the CLI's exit code for it
            rc = cli_main(["ev3", action, "--help"])
        except SystemExit as exc:
            rc = exc.code
        assert rc in (0, None)
        usage, description = capsys.readouterr().out.split("\n\n")[:2]
        assert usage.startswith(f"usage: lego-slam ev3 {action}")
        assert not description.startswith("options:") and len(description) > 20
