"""The paper's decision space: polar actions and numbered candidates.

A high-level action is a polar vector (r, theta) in the agent's frame (paper §3,
Appendix C.1): turn by theta (theta > 0 = to the left, as in Algorithm 1), then move
r metres forward. At every step the Action Proposal Module offers a few numbered
:class:`Candidate` actions; id 0 is always "turn around" (the paper's prompt: "choose
action 0 if you want to turn around"), ids 1..n are the arrows drawn on the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from compassnav.sim.types import Pose, wrap_angle

TURN_AROUND_ID = 0
"""Id of the 180-degree turn, present in every candidate set (paper Appendix C.1)."""


@dataclass(frozen=True)
class PolarAction:
    """Turn by ``theta`` radians (positive = left), then move ``r`` metres forward.

    ``theta`` is normalised to (-pi, pi] on construction, so ``3*pi/2`` becomes
    ``-pi/2`` (a right turn) and the turn-around ``pi`` stays a left turn, exactly as
    Algorithm 1 reads the sign.
    """

    r: float
    theta: float

    def __post_init__(self) -> None:
        r = float(self.r)
        theta = float(self.theta)
        if not (math.isfinite(r) and math.isfinite(theta)):
            raise ValueError(f"PolarAction needs finite r and theta, got ({self.r!r}, {self.theta!r})")
        if r < 0.0:
            raise ValueError(f"PolarAction radius must be >= 0, got {r}")
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "theta", wrap_angle(theta))

    @classmethod
    def turn_around(cls) -> PolarAction:
        return cls(0.0, math.pi)

    def landing(self, pose: Pose) -> tuple[float, float]:
        """World (x, y) reached by turning then moving straight from ``pose``."""
        yaw = pose.yaw + self.theta
        return (pose.x + self.r * math.cos(yaw), pose.y + self.r * math.sin(yaw))

    def final_yaw(self, pose: Pose) -> float:
        return wrap_angle(pose.yaw + self.theta)


@dataclass(frozen=True)
class Candidate:
    """One numbered option offered to the policy.

    ``landing`` is the world point the action leads to when computed from the current
    pose (the paper's "global landing coordinates", Appendix C.2); ``explored`` is the
    paper's e_i = 0 (True: the destination region was already explored).
    """

    id: int
    action: PolarAction
    landing: tuple[float, float]
    explored: bool

    @property
    def is_turn_around(self) -> bool:
        return self.id == TURN_AROUND_ID

    @property
    def r(self) -> float:
        return self.action.r

    @property
    def theta(self) -> float:
        return self.action.theta


def turn_around_candidate(pose: Pose, explored: bool = True) -> Candidate:
    """Id 0: turn 180 degrees in place; its landing point is the current position."""
    return Candidate(TURN_AROUND_ID, PolarAction.turn_around(), (float(pose.x), float(pose.y)), explored)


def landing_points(candidates: list[Candidate]) -> np.ndarray:
    """(N, 2) landing points of ``candidates`` in order."""
    if not candidates:
        return np.zeros((0, 2), dtype=np.float64)
    return np.array([c.landing for c in candidates], dtype=np.float64)
