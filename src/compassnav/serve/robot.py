"""What the relay needs from a robot: its latest camera frame, its latest odometry pose,
and a velocity input. :class:`~compassnav.serve.ros.bridge.RosRobot` (a ROS 2 node) and
:class:`~compassnav.serve.http_robot.HttpRobot` (a plain HTTP client robot) implement it.

Timestamps are the relay's own ``time.monotonic()`` at the moment a frame or pose
arrived, not the robot's clock: staleness is then a local subtraction, with no clock
synchronisation between the robot and the relay machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from compassnav.sim.types import Pose


@dataclass(frozen=True)
class Frame:
    """One camera frame: ``rgb`` HxWx3 uint8, ``depth`` HxW float32 metres aligned with it
    (0 = no return), received at ``stamp`` (relay monotonic seconds)."""

    rgb: np.ndarray
    depth: np.ndarray
    stamp: float


@dataclass(frozen=True)
class Odom:
    """One odometry pose in the robot's odometry frame (x, y metres, yaw rad CCW),
    received at ``stamp`` (relay monotonic seconds)."""

    pose: Pose
    stamp: float


class Robot(Protocol):
    """A robot the relay drives. ``latest_*`` return None until the first message."""

    def latest_frame(self) -> Frame | None: ...

    def latest_odom(self) -> Odom | None: ...

    def request_frame(self) -> None:
        """The relay is about to decide and waits for a frame taken from now on. A robot
        that streams frames ignores this; one that sends frames on demand sends one."""
        ...

    def send_velocity(self, linear: float, angular: float) -> None:
        """Command forward m/s and CCW rad/s now (a Twist's linear.x, angular.z)."""
        ...

    def stop(self) -> None:
        """Command zero velocity now (the safety stop)."""
        ...

    def finish(self, reason: str) -> None:
        """Navigation has ended (``reason``: stop, error, ...); the robot may be told."""
        ...
