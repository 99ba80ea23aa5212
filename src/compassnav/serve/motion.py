"""The turn-then-move controller, closed on odometry (paper Appendix C.1, Algorithm 1, on
a real base).

The server answers each decision with Algorithm 1's primitives (``turn_left`` /
``turn_right`` of ``turn_deg`` each, then ``move_forward`` of ``forward_step`` each). A
simulator applies them one by one; a wheeled robot cannot, so :class:`MotionPlan` sums
them into one turn and one straight distance, and :class:`MotionController` reaches both
from odometry: rotate in place until the turn error is within tolerance, then drive
straight along the reached heading (heading hold) until the distance is covered.
Speeds follow a braking profile (``v = sqrt(2 a d)`` near the target, so the base stops
on it without overshoot) and are rate-limited by the acceleration limits.

The controller is pure: :meth:`MotionController.update` takes a pose and a time and
returns a command, so it is tested by feeding it poses, without ROS or a server.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.sim.types import Pose, wrap_angle

PRIMITIVE_TURN_LEFT = "turn_left"
PRIMITIVE_TURN_RIGHT = "turn_right"
PRIMITIVE_MOVE_FORWARD = "move_forward"
PRIMITIVES = (PRIMITIVE_TURN_LEFT, PRIMITIVE_TURN_RIGHT, PRIMITIVE_MOVE_FORWARD)
"""The primitive names the server's step reply uses (habitat's, lower case)."""


class MotionConfig(StrictModel):
    """Speed limits, gains and tolerances of the closed-loop turn-then-move controller.
    The defaults suit a small indoor base (the paper's ROSMASTER X3 class)."""

    max_linear: float = Field(0.3, gt=0.0, le=3.0, description="top forward speed, m/s")
    max_angular: float = Field(0.8, gt=0.0, le=6.0, description="top turn rate, rad/s")
    max_linear_accel: float = Field(0.5, gt=0.0, le=10.0, description="forward acceleration / braking limit, m/s^2")
    max_angular_accel: float = Field(1.5, gt=0.0, le=20.0, description="turn acceleration / braking limit, rad/s^2")
    min_linear: float = Field(0.03, ge=0.0, le=1.0, description="slowest commanded forward speed while not there yet, m/s "
                              "(below it real bases stall on friction)")
    min_angular: float = Field(0.1, ge=0.0, le=2.0, description="slowest commanded turn rate while not there yet, rad/s")
    linear_gain: float = Field(1.5, gt=0.0, description="forward speed per metre left, 1/s (P term)")
    angular_gain: float = Field(2.0, gt=0.0, description="turn rate per radian left, 1/s (P term)")
    heading_gain: float = Field(2.0, ge=0.0, description="turn rate per radian of heading error while driving, 1/s")
    yaw_tolerance: float = Field(math.radians(2.0), gt=0.0, lt=0.5, description="turn done within this, rad (2 deg)")
    distance_tolerance: float = Field(0.02, gt=0.0, lt=0.5, description="drive done within this, metres")
    action_timeout_s: float = Field(30.0, gt=0.0, description="one action's longest execution, s; then it ends as TIMEOUT")
    blocked_after_s: float = Field(2.0, gt=0.0, description="no odometry progress for this long ends the action as BLOCKED, s")
    progress_yaw: float = Field(math.radians(1.0), gt=0.0, description="turn progress that counts as progress, rad")
    progress_distance: float = Field(0.01, gt=0.0, description="drive progress that counts as progress, metres")


@dataclass(frozen=True)
class MotionPlan:
    """One decision's motion: turn by ``turn`` radians (positive = left), then drive
    ``distance`` metres straight."""

    turn: float
    distance: float

    @classmethod
    def from_primitives(cls, primitives: Sequence[str], turn_deg: float, forward_step: float) -> MotionPlan:
        """Algorithm 1's primitive list summed into one plan. The list is turns then moves;
        a turn after a move is refused (it would not be turn-then-move), as is an unknown
        name, so a changed server contract fails loudly here."""
        turn, distance, moving = 0.0, 0.0, False
        for name in primitives:
            if name not in PRIMITIVES:
                raise ValueError(f"unknown primitive {name!r}; expected one of {', '.join(PRIMITIVES)}")
            if name == PRIMITIVE_MOVE_FORWARD:
                distance += forward_step
                moving = True
            elif moving:
                raise ValueError(f"primitive {name!r} after move_forward: expected turns, then moves")
            else:
                turn += math.radians(turn_deg) * (1.0 if name == PRIMITIVE_TURN_LEFT else -1.0)
        return cls(turn, distance)


class Phase(str, Enum):
    """Where an action's execution is; the last three are final."""

    TURN = "turn"
    DRIVE = "drive"
    DONE = "done"
    BLOCKED = "blocked"
    TIMEOUT = "timeout"

    @property
    def final(self) -> bool:
        return self in (Phase.DONE, Phase.BLOCKED, Phase.TIMEOUT)


@dataclass(frozen=True)
class Command:
    """A velocity command: forward m/s and counter-clockwise rad/s (a Twist's linear.x
    and angular.z)."""

    linear: float = 0.0
    angular: float = 0.0


STOP = Command()


def _clamp(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))


def _approach(error: float, gain: float, top: float, accel: float, floor: float) -> float:
    """Signed speed towards a target ``error`` away: the P term, capped by the top speed
    and by the braking curve sqrt(2 a |e|), never below ``floor`` (friction)."""
    e = abs(error)
    speed = max(floor, min(top, gain * e, math.sqrt(2.0 * accel * e)))
    return math.copysign(speed, error)


class MotionController:
    """Executes one :class:`MotionPlan` at a time from odometry poses.

    Call :meth:`start` with the plan and the pose at the start, then :meth:`update` at the
    control rate with each new pose; it returns the command to send now and updates
    :attr:`phase`. Once the phase is final the command is :data:`STOP`.
    """

    def __init__(self, config: MotionConfig | None = None) -> None:
        self.config = config if config is not None else MotionConfig()
        self.phase = Phase.DONE
        self._plan = MotionPlan(0.0, 0.0)
        self._last = STOP
        self._best = 0.0

    def start(self, plan: MotionPlan, pose: Pose, now: float) -> None:
        """Begin ``plan`` from ``pose`` at time ``now`` (seconds, any monotonic clock)."""
        self._plan = plan
        self._t0 = self._t_prev = now
        self._yaw_prev = pose.yaw
        self._turned = 0.0  # accumulated (unwrapped) yaw change: a 180-degree left turn stays left
        self._heading = wrap_angle(pose.yaw + plan.turn)  # the heading the drive holds
        self._origin = (pose.x, pose.y)
        self._last = STOP
        self._enter(Phase.TURN if abs(plan.turn) >= self.config.yaw_tolerance else Phase.DRIVE, pose, now)

    @property
    def remaining(self) -> float:
        """What is left of the current phase: radians (turn) or metres (drive)."""
        return self._best

    def update(self, pose: Pose, now: float) -> Command:
        """The command to send at ``now`` given the odometry ``pose``."""
        cfg = self.config
        self._turned += wrap_angle(pose.yaw - self._yaw_prev)
        self._yaw_prev = pose.yaw
        dt = max(0.0, now - self._t_prev)
        self._t_prev = now
        if self.phase.final:
            return STOP
        if now - self._t0 > cfg.action_timeout_s:
            return self._finish(Phase.TIMEOUT)
        if self.phase == Phase.TURN:
            error = self._plan.turn - self._turned
            if abs(error) >= cfg.yaw_tolerance:
                if self._stalled(abs(error), cfg.progress_yaw, now):
                    return self._finish(Phase.BLOCKED)
                turn = _approach(error, cfg.angular_gain, cfg.max_angular, cfg.max_angular_accel, cfg.min_angular)
                return self._limit(Command(0.0, turn), dt)
            self._enter(Phase.DRIVE, pose, now)  # turned: drive from here, on this tick
            if self.phase.final:
                return self._finish(self.phase)
        error = self._distance_left(pose)
        if error < cfg.distance_tolerance:
            return self._finish(Phase.DONE)
        if self._stalled(error, cfg.progress_distance, now):
            return self._finish(Phase.BLOCKED)
        hold = _clamp(cfg.heading_gain * wrap_angle(self._heading - pose.yaw), cfg.max_angular)
        want = Command(_approach(error, cfg.linear_gain, cfg.max_linear, cfg.max_linear_accel, cfg.min_linear), hold)
        return self._limit(want, dt)

    # -- internals -------------------------------------------------------------------------
    def _enter(self, phase: Phase, pose: Pose, now: float) -> None:
        self.phase = phase
        if phase == Phase.DRIVE:
            self._origin = (pose.x, pose.y)
            if self._plan.distance < self.config.distance_tolerance:
                self.phase = Phase.DONE
                return
        self._best = abs(self._plan.turn - self._turned) if phase == Phase.TURN else self._plan.distance
        self._t_progress = now

    def _distance_left(self, pose: Pose) -> float:
        """Plan distance minus the progress along the held heading since the drive began."""
        dx, dy = pose.x - self._origin[0], pose.y - self._origin[1]
        along = dx * math.cos(self._heading) + dy * math.sin(self._heading)
        return self._plan.distance - along

    def _stalled(self, error: float, step: float, now: float) -> bool:
        """True when the error has not dropped by ``step`` for ``blocked_after_s``."""
        if error <= self._best - step:
            self._best, self._t_progress = error, now
        return now - self._t_progress > self.config.blocked_after_s

    def _limit(self, want: Command, dt: float) -> Command:
        """``want`` rate-limited from the last command by the acceleration limits."""
        cfg = self.config
        dv, dw = cfg.max_linear_accel * dt, cfg.max_angular_accel * dt
        cmd = Command(self._last.linear + _clamp(want.linear - self._last.linear, dv),
                      self._last.angular + _clamp(want.angular - self._last.angular, dw))
        self._last = cmd
        return cmd

    def _finish(self, phase: Phase) -> Command:
        self.phase = phase
        self._last = STOP
        return STOP
