"""Shared fixtures: the real reference data in ``../shared/data`` and the bundled data."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest

from lego_slam.core import data

REPO = Path(__file__).resolve().parents[1]


def shared_data_root() -> Path:
    """``../shared/data`` beside the checkout (override with ``LEGO_SLAM_SHARED_DATA``)."""
    return data.shared_root()


@pytest.fixture(scope="session")
def shared_data():
    """Return a function ``shared_data("carmen/aces.clf.bz2") -> Path``.

    A missing file fails the test under CI (``CI=true``) and skips it elsewhere.
    """

    def get(relative: str) -> Path:
        p = shared_data_root() / relative
        if not p.exists():
            msg = f"real reference data {relative} missing at {p}"
            if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
                pytest.fail(msg + " (CI must have ../shared/data)")
            pytest.skip(msg)
        return p

    return get


@pytest.fixture(autouse=True)
def token_file(tmp_path, monkeypatch):
    """No test reads or creates the real ``~/.config/lego-slam/ev3.token``: the EV3 token file is a temporary one."""
    from lego_slam.ev3 import auth  # only its variable name; keeps conftest's imports light

    path = tmp_path / "ev3.token"
    monkeypatch.setenv(auth.TOKEN_ENV, str(path))
    return path


@pytest.fixture
def caplog_info(caplog):
    """``caplog`` recording the EV3 link's INFO messages."""
    caplog.set_level(logging.INFO, logger="lego_slam.ev3")
    return caplog
