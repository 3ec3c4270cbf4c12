"""Shared by the tests/test_ros2_*.py files: skip (or, under CI, fail) without rclpy; offline references."""

from __future__ import annotations

import os

import pytest

from lego_slam.ros2.runtime import INSTALL_HINT, rclpy_available


def require_ros() -> None:
    """Module-level guard: rclpy missing → skip locally, fail under ``CI=true`` (CI installs the extra)."""
    if rclpy_available():
        return
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"CI=true but rclpy is not importable ({INSTALL_HINT})", pytrace=False)
    pytest.skip(f"rclpy not importable ({INSTALL_HINT})", allow_module_level=True)
