"""``lego-slam ros icp`` and ``lego-slam ros play`` as separate processes on a private loopback domain."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from ros2_support import own_process, require_ros

require_ros()


from nav_msgs.msg import Odometry  # noqa: E402

from lego_slam.core import data  # noqa: E402
from lego_slam.icp.odometry import odometry_from_recording  # noqa: E402
from lego_slam.io import open_recording  # noqa: E402
from lego_slam.ros2.convert import odom_pose_from_msg  # noqa: E402
from lego_slam.ros2.harness import LiveSession  # noqa: E402

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow

BAG = data.path("bags/room_loop")


def _lego_slam(*args: str) -> subprocess.Popen:
    """``python -m lego_slam.ros2 ...`` in its own process group (killed as a group on cleanup)."""
    cmd = [sys.executable, "-m", "lego_slam.ros2", *args]
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def _stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 10.0) -> tuple[int, str]:
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        return -9, err
    return proc.returncode, err


@own_process()
def test_cli_nodes_in_their_own_processes():
    procs = []
    try:
        with LiveSession() as s:
            dom = ["--localhost", "--domain-id", str(s.domain_id)]
            got = s.collect("/odom_icp", Odometry, convert=odom_pose_from_msg)
            icp = _lego_slam("icp", *dom, "-p", "scan_qos:=reliable", "-p", "qos_depth:=1000")
            procs.append(icp)
            watcher = s.nodes[
                -1
            ]  # the collector's node sees the graph: wait until the icp process subscribed
            assert s.wait_for(
                lambda: watcher.count_subscribers("/scan") >= 1 or icp.poll() is not None, timeout=60
            )
            assert icp.poll() is None, _stop(icp)[1]
            play = _lego_slam("play", str(BAG), "--duration", "4", "--rate", "4", *dom, "-p", "reliable:=true",
                              "-p", "wait_for_subscribers:=1", "-p", "wait_timeout:=30")  # fmt: skip
            procs.append(play)
            assert play.wait(timeout=60) == 0, play.stderr.read()
            if not s.wait_for(lambda: len(got) >= 40, timeout=20):
                code, err = _stop(icp)
                pytest.fail(f"{len(got)} poses from `lego-slam ros icp` (exit {code}): {err[-2000:]}")
            code, err = _stop(icp)  # Ctrl-C: a clean exit
            assert code == 0, err
    finally:
        for p in procs:
            if p.poll() is None:
                _stop(p, signal.SIGKILL, 5.0)
    off = odometry_from_recording(open_recording(BAG)).trajectory
    st = np.array([t for t, _ in got])
    idx = np.searchsorted(off.stamps, st)
    np.testing.assert_array_equal(off.stamps[idx], st)
    np.testing.assert_allclose(np.array([p for _, p in got])[:, :2], off.se2[idx, :2], atol=1e-9, rtol=0)


def test_cli_rejects_a_bad_parameter(capsys):
    from lego_slam.cli import main

    assert main(["ros", "icp", "-p", "voxle:=0.1"]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'voxle'" in err and err.count("\n") == 1
    assert main(["ros", "play", str(BAG.parent / "no_such_bag")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["icp", "map", "aruco", "play"])
def test_cli_lists_the_library_defaults(kind, capsys):
    from lego_slam.cli import main

    assert main(["ros", kind, "--list"] + (["x"] if kind == "play" else [])) == 0
    out = capsys.readouterr().out
    if kind == "icp":
        from lego_slam.icp.odometry import LidarOdometryConfig

        assert f"voxel: {LidarOdometryConfig().voxel!r}" in out and "mode: 'scan2map'" in out
    elif kind == "map":
        assert "resolution: 0.05" in out and "size: [20.0, 20.0]" in out
    elif kind == "aruco":
        assert "dictionary: 'DICT_4X4_100'" in out and "size: 0.12" in out
    else:
        assert "rate: 1.0" in out
