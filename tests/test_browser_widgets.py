"""What a student sees: the notebooks' widgets in JupyterLab in a real Chromium (playwright).

Runs notebook 05 (and 06) in a copy, moves the ICP explorer's initial-rotation
slider (and 06's map slider) with the keyboard and checks that the figure and
the readout change and that the page logs no error.  Skipped when
``/usr/bin/chromium`` or playwright is missing (see docs/developing.md).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
TOKEN = "browser-test"
PANEL = ".jp-NotebookPanel:not(.lm-mod-hidden)"

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_server(url: str, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"jupyter lab exited with {proc.returncode} before answering")
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.5)
    raise AssertionError(f"jupyter lab did not answer {url} within {timeout:.0f} s")


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A JupyterLab server on a free port serving copies of notebooks 05 and 06; yields its base URL."""
    if not CHROMIUM.exists():
        pytest.skip("no /usr/bin/chromium: apt-get install chromium (see docs/developing.md)")
    pytest.importorskip("playwright.sync_api", reason="playwright missing: pip install playwright")
    root = tmp_path_factory.mktemp("lab")
    for name in ("05_correspondences.ipynb", "06_occupancy_grid.ipynb"):
        shutil.copy(REPO / "notebooks" / name, root / name)
    port = _free_port()
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}", "--ServerApp.ip=127.0.0.1",
           f"--ServerApp.token={TOKEN}", f"--ServerApp.root_dir={root}", "--ServerApp.open_browser=False"]  # fmt: skip
    if os.geteuid() == 0:
        cmd.append("--allow-root")
    env = dict(
        os.environ,
        JUPYTER_CONFIG_DIR=str(root / ".jupyter"),
        MPLBACKEND="module://matplotlib_inline.backend_inline",
    )
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    try:
        base = f"http://127.0.0.1:{port}"
        _wait_for_server(f"{base}/api/status?token={TOKEN}", proc)
        yield base
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # the server and the kernels it started
            proc.wait(timeout=15)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        try:
            yield b
        finally:
            b.close()


def _run_all(page, base: str, notebook: str, timeout_s: float) -> list[str]:
    """Open ``notebook``, Run All, wait until every cell ran; returns the page errors seen."""
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.on("console", lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.goto(f"{base}/lab/tree/{notebook}?token={TOKEN}&reset", timeout=60_000)
    page.wait_for_selector(f"{PANEL} .jp-Cell", timeout=60_000)
    idle = (
        "() => { const s = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden) "
        ".jp-Notebook-ExecutionIndicator'); return s && s.getAttribute('data-status') === 'idle'; }"
    )
    page.wait_for_function(idle, timeout=60_000)
    time.sleep(3.0)  # the kernel can report idle once before it takes requests
    page.wait_for_function(idle, timeout=60_000)
    page.click("#jp-MainMenu >> text=Run")
    page.click("li.lm-Menu-item:has-text('Run All Cells')")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        prompts = page.eval_on_selector_all(
            f"{PANEL} .jp-CodeCell .jp-InputPrompt", "els => els.map(e => e.textContent.trim())"
        )
        if prompts and all(p and p != "[*]:" and p != "[ ]:" for p in prompts):
            page.wait_for_function(idle, timeout=30_000)
            return errors
        time.sleep(1.0)
    raise AssertionError(f"{notebook}: not every cell ran within {timeout_s:.0f} s: {prompts}")


def _widget(page, label: str):
    """The widget box (a jupyter-widgets VBox) holding a slider whose description is ``label``."""
    box = page.locator(f"{PANEL} .widget-vbox").filter(has=page.locator(f".widget-label:text-is('{label}')"))
    box.first.wait_for(timeout=30_000)
    return box.first


def _image(box) -> str:
    img = box.locator(".jp-OutputArea-output img").first
    img.wait_for(timeout=30_000)
    return img.get_attribute("src")


def _press(page, box, label: str, key: str, times: int = 1) -> None:
    row = box.locator(".widget-slider, .widget-hslider").filter(
        has=page.locator(f".widget-label:text-is('{label}')")
    )
    handle = row.first.locator(".noUi-handle")
    handle.focus()
    for _ in range(times):
        handle.press(key)


def _changed(box, before: str, timeout_s: float = 30.0) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        now = _image(box)
        if now and now != before:
            return now
        time.sleep(0.3)
    raise AssertionError(f"the figure did not change within {timeout_s:.0f} s of moving the slider")


def _errors(errors: list[str]) -> list[str]:
    return [e for e in errors if "favicon" not in e]


def _close(page, shots) -> None:
    """Close the page; keep its screenshots where ``LEGO_SLAM_SCREENSHOTS`` says."""
    page.close()
    keep = os.environ.get("LEGO_SLAM_SCREENSHOTS")
    if keep:
        shutil.copytree(shots, keep, dirs_exist_ok=True)


def test_icp_explorer_reacts_in_the_browser(lab, browser, tmp_path):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    try:
        errors = _run_all(page, lab, "05_correspondences.ipynb", timeout_s=120)
        box = _widget(page, "initial rotation [°]")
        box.scroll_into_view_if_needed()
        readout = box.locator(".widget-html-content").first
        text0, img0 = readout.inner_text(), _image(box)
        assert "scan 200 → scan 205" in text0 and "RMSE over inliers" in text0, text0
        box.screenshot(path=str(tmp_path / "explorer_start.png"))
        _press(page, box, "initial rotation [°]", "ArrowRight", times=2)  # 10° → 20°
        img1 = _changed(box, img0)
        page.wait_for_function(
            "el => el.innerText.includes('yaw +20°')", arg=readout.element_handle(), timeout=30_000
        )
        assert readout.inner_text() != text0
        box.screenshot(path=str(tmp_path / "explorer_20deg.png"))
        _press(page, box, "initial rotation [°]", "ArrowRight", times=8)  # → 60°: ICP misses the pose
        _changed(box, img1)
        page.wait_for_function(
            "el => el.innerText.includes('missed')", arg=readout.element_handle(), timeout=30_000
        )
        box.screenshot(path=str(tmp_path / "explorer_60deg.png"))
        assert _errors(errors) == [], errors
    finally:
        _close(page, tmp_path)


def test_map_slider_reacts_in_the_browser(lab, browser, tmp_path):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    try:
        errors = _run_all(page, lab, "06_occupancy_grid.ipynb", timeout_s=120)
        box = _widget(page, "snapshot")
        box.scroll_into_view_if_needed()
        img0 = _image(box)
        label = box.locator(".widget-readout").first
        last = label.inner_text().strip()
        box.screenshot(path=str(tmp_path / "map_last.png"))
        _press(page, box, "snapshot", "Home")
        _changed(box, img0)
        assert label.inner_text().strip() == "1" and last != "1", (last, label.inner_text())
        box.screenshot(path=str(tmp_path / "map_first.png"))
        assert _errors(errors) == [], errors
    finally:
        _close(page, tmp_path)
