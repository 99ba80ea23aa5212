"""Conversions between compassnav's frame and habitat's, for episode files.

compassnav (docs/architecture.md, "Frames, units, angles"): ground plane (x, y), z up, yaw
counter-clockwise from +x.
habitat-sim: y up, the agent looks along its local -z; a position is ``[x, height, z]`` and
a rotation is a quaternion ``[qx, qy, qz, qw]`` (habitat's episode files store quaternion
coefficients in this order, ``quaternion.as_float_array`` reversed to x, y, z, w).

With ``habitat = [x, height, -y]`` the ground axes map as x -> x and y -> -z, and a rotation
by ``theta`` about habitat's +y turns the view direction -z into ``(-sin theta, -cos theta)``
in (x, z), i.e. ``(-sin theta, cos theta)`` in our (x, y): so ``yaw = theta + pi/2``.
Only episode files and the habitat backend cross this boundary.
"""

from __future__ import annotations

import math

import numpy as np

from compassnav.sim.types import Pose, wrap_angle

HABITAT_YAW_OFFSET = math.pi / 2.0
"""Our yaw minus habitat's rotation angle about +y (habitat's agent faces -z, ours +x at yaw 0)."""


def to_habitat_position(xy: np.ndarray, height: float = 0.0) -> list[float]:
    """Our ground point (x, y) at ``height`` -> habitat ``[x, height, -y]``."""
    x, y = (float(v) for v in np.asarray(xy, dtype=np.float64).reshape(2))
    return [x, float(height), -y]


def from_habitat_position(position: list[float] | np.ndarray) -> tuple[np.ndarray, float]:
    """Habitat ``[x, height, z]`` -> (our (x, y), height)."""
    p = np.asarray(position, dtype=np.float64).reshape(3)
    return np.array([p[0], -p[2]]), float(p[1])


def yaw_to_habitat_rotation(yaw: float) -> list[float]:
    """Our yaw -> habitat quaternion ``[qx, qy, qz, qw]`` about +y."""
    theta = float(yaw) - HABITAT_YAW_OFFSET
    return [0.0, math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0)]


def habitat_rotation_to_yaw(rotation: list[float] | np.ndarray) -> float:
    """Habitat quaternion ``[qx, qy, qz, qw]`` -> our yaw in (-pi, pi].

    Any unit quaternion is accepted: the agent's view direction (local -z) is rotated and
    projected on the ground, so small tilts in third-party files do not break loading.
    """
    q = np.asarray(rotation, dtype=np.float64).reshape(4)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or norm == 0.0:
        raise ValueError(f"rotation {list(q)} is not a valid quaternion")
    qx, qy, qz, qw = q / norm
    if abs(qx) < 1e-12 and abs(qz) < 1e-12:
        # Pure rotation about +y (what we write): exact closed form, no projection rounding.
        return wrap_angle(2.0 * math.atan2(qy, qw) + HABITAT_YAW_OFFSET)
    # Rotate v = (0, 0, -1) by q: forward = -(third column of the rotation matrix).
    fx = -(2.0 * (qx * qz + qw * qy))
    fz = -(1.0 - 2.0 * (qx * qx + qy * qy))
    if math.hypot(fx, fz) < 1e-9:
        raise ValueError(f"rotation {list(q)} looks straight up or down; no heading on the ground")
    return wrap_angle(math.atan2(-fz, fx))


def pose_to_habitat(pose: Pose, height: float = 0.0) -> tuple[list[float], list[float]]:
    """Pose -> (habitat position, habitat rotation)."""
    return to_habitat_position((pose.x, pose.y), height), yaw_to_habitat_rotation(pose.yaw)


def pose_from_habitat(position: list[float], rotation: list[float]) -> Pose:
    """(habitat position, habitat rotation) -> Pose (height dropped)."""
    xy, _ = from_habitat_position(position)
    return Pose(float(xy[0]), float(xy[1]), habitat_rotation_to_yaw(rotation))
