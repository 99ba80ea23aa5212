"""The odometry-closed turn-then-move controller, driven by a simulated integrator: a
unicycle that applies each command for one control period (optionally blocked by a wall
or slowed down), and whose pose is fed back as odometry. No ROS, no server."""

from __future__ import annotations

import math

import pytest

from compassnav.serve.motion import (
    STOP,
    Command,
    MotionConfig,
    MotionController,
    MotionPlan,
    Phase,
)
from compassnav.sim.types import Pose, wrap_angle

DT = 0.05  # 20 Hz control
TURN_DEG = 30.0
STEP_M = 0.25


def _integrate(pose: Pose, cmd: Command, dt: float, wall_x: float | None = None) -> Pose:
    yaw = wrap_angle(pose.yaw + cmd.angular * dt)
    x = pose.x + cmd.linear * dt * math.cos(yaw)
    y = pose.y + cmd.linear * dt * math.sin(yaw)
    if wall_x is not None:
        x = min(x, wall_x)
    return Pose(x, y, yaw)


def _run(plan: MotionPlan, pose: Pose, config: MotionConfig | None = None, wall_x: float | None = None,
         max_s: float = 60.0) -> tuple[MotionController, Pose, list[Command]]:
    ctl = MotionController(config)
    ctl.start(plan, pose, 0.0)
    cmds: list[Command] = []
    t = 0.0
    while not ctl.phase.final and t < max_s:
        t += DT
        cmd = ctl.update(pose, t)
        cmds.append(cmd)
        pose = _integrate(pose, cmd, DT, wall_x)
    return ctl, pose, cmds


def test_primitives_sum_to_one_turn_and_one_distance() -> None:
    plan = MotionPlan.from_primitives(["turn_left", "turn_left", "move_forward", "move_forward", "move_forward"],
                                      TURN_DEG, STEP_M)
    assert plan.turn == pytest.approx(math.radians(60.0))
    assert plan.distance == pytest.approx(0.75)
    right = MotionPlan.from_primitives(["turn_right"], TURN_DEG, STEP_M)
    assert right.turn == pytest.approx(-math.radians(30.0)) and right.distance == 0.0


@pytest.mark.parametrize("bad", [["jump"], ["move_forward", "turn_left"]])
def test_a_primitive_list_that_is_not_turn_then_move_is_refused(bad: list[str]) -> None:
    with pytest.raises(ValueError):
        MotionPlan.from_primitives(bad, TURN_DEG, STEP_M)


def test_turns_in_place_then_drives_straight_to_the_target() -> None:
    start = Pose(1.0, 2.0, 0.3)
    plan = MotionPlan(math.radians(-60.0), 1.0)
    ctl, end, cmds = _run(plan, start)
    assert ctl.phase == Phase.DONE
    cfg = ctl.config
    target = start.moved(1.0, math.radians(-60.0))
    assert abs(wrap_angle(end.yaw - target.yaw)) < 2 * cfg.yaw_tolerance
    assert math.hypot(end.x - target.x, end.y - target.y) < 2 * cfg.distance_tolerance
    turning = [c for c in cmds if c.linear == 0.0 and c.angular != 0.0]
    assert turning and all(c.angular < 0.0 for c in turning)  # a right turn, in place
    assert cmds[-1] == STOP


def test_speed_and_acceleration_limits_hold() -> None:
    cfg = MotionConfig(max_linear=0.2, max_angular=0.5, max_linear_accel=0.4, max_angular_accel=1.0)
    _, _, cmds = _run(MotionPlan(math.radians(90.0), 1.5), Pose(0.0, 0.0, 0.0), cfg)
    prev = STOP
    for c in cmds[:-1]:  # the final STOP may drop to zero at once: the braking curve got it near zero
        assert 0.0 <= c.linear <= cfg.max_linear + 1e-9
        assert abs(c.angular) <= cfg.max_angular + 1e-9
        assert abs(c.linear - prev.linear) <= cfg.max_linear_accel * DT + 1e-9
        assert abs(c.angular - prev.angular) <= cfg.max_angular_accel * DT + 1e-9
        prev = c
    assert abs(cmds[-2].linear) <= 2 * cfg.max_linear_accel * DT  # slow on arrival, not an emergency stop


def test_a_turn_around_turns_left_all_the_way() -> None:
    plan = MotionPlan.from_primitives(["turn_left"] * 6, TURN_DEG, STEP_M)
    ctl, end, cmds = _run(plan, Pose(0.0, 0.0, 0.1))
    assert ctl.phase == Phase.DONE
    assert all(c.angular >= 0.0 for c in cmds)
    assert abs(wrap_angle(end.yaw - (0.1 + math.pi))) < 2 * ctl.config.yaw_tolerance


def test_an_empty_plan_is_done_at_once() -> None:
    ctl = MotionController()
    ctl.start(MotionPlan(0.0, 0.0), Pose(0.0, 0.0, 0.0), 0.0)
    assert ctl.phase == Phase.DONE
    assert ctl.update(Pose(0.0, 0.0, 0.0), DT) == STOP


def test_no_odometry_progress_ends_the_action_as_blocked() -> None:
    cfg = MotionConfig(blocked_after_s=1.0)
    ctl, end, cmds = _run(MotionPlan(0.0, 2.0), Pose(0.0, 0.0, 0.0), cfg, wall_x=0.5)
    assert ctl.phase == Phase.BLOCKED
    assert end.x == pytest.approx(0.5)
    assert cmds[-1] == STOP
    assert len(cmds) * DT < 0.5 / cfg.min_linear  # stopped soon after the wall, not at the timeout


def test_an_action_that_takes_too_long_ends_as_timeout() -> None:
    cfg = MotionConfig(action_timeout_s=1.0, max_linear=0.1)
    ctl, end, _ = _run(MotionPlan(0.0, 2.0), Pose(0.0, 0.0, 0.0), cfg)
    assert ctl.phase == Phase.TIMEOUT
    assert 0.0 < end.x < 2.0


def test_heading_hold_corrects_a_drift_while_driving() -> None:
    ctl = MotionController()
    ctl.start(MotionPlan(0.0, 1.0), Pose(0.0, 0.0, 0.0), 0.0)
    t, pose = 0.0, Pose(0.0, 0.0, 0.0)
    for _ in range(10):  # get up to speed
        t += DT
        pose = _integrate(pose, ctl.update(pose, t), DT)
    drifted = Pose(pose.x, pose.y, pose.yaw - 0.1)  # the base yawed right (a wheel slipped)
    cmd = ctl.update(drifted, t + DT)
    assert cmd.angular > 0.0 and cmd.linear > 0.0
