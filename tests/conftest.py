"""Test harness shared by every test.

- Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (DDS discovery stays on loopback) and a
  per-run ``ROS_DOMAIN_ID`` for this process and every subprocess, before rclpy is imported.
- ``procs``: starts project executables from the built workspace as subprocesses and always
  stops and reaps them (by PID / process group), even when the test fails or times out.
- ``ros``: an in-process rclpy context with a helper to spin until a condition holds.
"""

from __future__ import annotations

import os
import random

# Before anything imports rclpy.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if not os.environ.get("ROS_DOMAIN_ID"):
    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 101))
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("PYTHONUNBUFFERED", "1")

from collections.abc import Iterator
from pathlib import Path

import pytest

from harness import ProcessManager, RosHarness, repo_root


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[ProcessManager]:
    manager = ProcessManager(repo_root() / "ros2_ws" / "install", tmp_path / "logs")
    try:
        yield manager
    finally:
        manager.stop_all()


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
