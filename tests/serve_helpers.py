"""Shared by the serve tests: ROS 2 isolation and a small simulator profile."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from compassnav.sim.config import SimConfig

TEST_RES_FACTOR = 6
"""1920x1080 / 6 = 320x180: renders in milliseconds on CPU."""


def isolate_ros() -> None:
    """Keep DDS discovery on this machine, in a domain of this process's own (concurrent
    test runs on the machine do not hear each other). Call before any rclpy.init."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))


def small_sim_config() -> SimConfig:
    return SimConfig.model_validate({"camera": {"res_factor": TEST_RES_FACTOR}})


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.02) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.1f} s waiting for {what}")
        time.sleep(poll_s)
