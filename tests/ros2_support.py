"""Shared by the live ROS 2 tests: skip (or, under CI, fail) without rclpy; run a module in its own process.

Live DDS tests that share one pytest process disturb each other: the heap,
threads and rclpy state every earlier test leaves behind, and the pauses
they cause (a full garbage collection, a call into rclpy that holds the
GIL), land in the middle of the next test's timing.  :func:`own_process`
runs the decorated tests of a module together in a fresh
``python -m pytest`` child, on loopback only, bounded in time (the child's
process group is killed when it overruns), and reports each test's own
outcome in the parent.
"""

from __future__ import annotations

import inspect
import os
import signal
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from lego_slam.ros2.runtime import INSTALL_HINT, loopback_env, rclpy_available

CHILD_ENV = "LEGO_SLAM_ROS_TEST_CHILD"
_RESULTS: dict[str, dict[str, tuple[str, str]]] = {}  # module file → test name → (outcome, text)


def require_ros() -> None:
    """Module-level guard: rclpy missing → skip locally, fail under ``CI=true`` (CI installs the extra)."""
    if rclpy_available():
        return
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"CI=true but rclpy is not importable ({INSTALL_HINT})", pytrace=False)
    pytest.skip(f"rclpy not importable ({INSTALL_HINT})", allow_module_level=True)


def own_process(timeout: float = 60.0):
    """Decorator: the test runs in a fresh process, with the module's other decorated tests selected.

    In the parent the test is replaced by one that (the first time, for
    all selected decorated tests of its module) starts ``python -m pytest``
    on them with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, waits at most
    the sum of their ``timeout`` seconds (then kills the child's process
    group), and passes, fails (with the child's report) or skips like the
    test did in the child.  In the child (``CHILD_ENV`` set)
    the test is the original function, fixtures and all.
    """

    def decorate(fn):
        if os.environ.get(CHILD_ENV):
            return fn

        def proxy(request):
            path = str(request.node.path)
            if path not in _RESULTS:
                mine = {
                    it.name: it.obj._own_process
                    for it in request.session.items
                    if str(it.path) == path and getattr(getattr(it, "obj", None), "_own_process", 0)
                }
                _RESULTS[path] = _run_child(path, list(mine), request.config.rootpath, sum(mine.values()))
            outcome, text = _RESULTS[path].get(request.node.name, ("error", "not reported by the child"))
            if outcome == "skipped":
                pytest.skip(text)
            if outcome != "passed":
                pytest.fail(f"in its own process: {outcome}\n{text}", pytrace=False)

        proxy.__name__, proxy.__doc__, proxy.__module__ = fn.__name__, fn.__doc__, fn.__module__
        proxy.__signature__ = inspect.Signature(
            [inspect.Parameter("request", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
        )
        proxy._own_process = float(timeout)  # seconds this test may take in the child
        return proxy

    return decorate


def _run_child(path: str, names: list[str], rootdir: Path, timeout: float) -> dict[str, tuple[str, str]]:
    """Run tests ``names`` of file ``path`` in a child pytest; returns name → (outcome, report text)."""
    with tempfile.TemporaryDirectory(prefix="lego-slam-ros-test-") as tmp:
        xml = Path(tmp) / "report.xml"
        cmd = [sys.executable, "-m", "pytest", "-v", "-p", "no:cacheprovider", "-o", "addopts=",
               "-p", "no:nbval", "-p", "no:dash", "-o", "junit_logging=all", f"--junitxml={xml}", *[f"{path}::{n}" for n in names]]  # fmt: skip
        env = loopback_env(base=os.environ) | {CHILD_ENV: "1"}
        proc = subprocess.Popen(
            cmd, cwd=rootdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True,
        )  # fmt: skip
        try:
            out, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
            done = {n: "passed" for n in names if f"::{n} PASSED" in out}  # -v lines of those that finished
            done |= {n: "failed" for n in names if f"::{n} FAILED" in out}
            late = f"the module's child was killed after {timeout:.0f} s"
            return {n: (done.get(n, "timeout"), f"{late}\n{out[-4000:]}") for n in names}
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if not xml.exists():
            return {n: ("error", f"exit {proc.returncode}, no report\n{out[-4000:]}") for n in names}
        results = {}
        for case in ET.parse(xml).getroot().iter("testcase"):
            outcome, text = "passed", ""
            for tag in ("failure", "error", "skipped"):
                el = case.find(tag)
                if el is not None:
                    outcome = {"failure": "failed"}.get(tag, tag)
                    text = el.get("message", "") if tag == "skipped" else (el.text or el.get("message", ""))
                    break
            for stream in ("system-out", "system-err") if outcome != "passed" else ():
                captured = "" if case.find(stream) is None else (case.find(stream).text or "")
                if any(line and not line.startswith("---") for line in captured.splitlines()):
                    text += f"\n--- {stream}\n" + captured[-3000:]
            results[case.get("name")] = (outcome, text)
        return results
