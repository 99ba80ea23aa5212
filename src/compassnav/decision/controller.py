"""Turn-then-move low-level controller (paper Appendix C.1, Algorithm 1).

A polar action (r, theta) becomes ``ceil(|theta| in degrees / 30)`` turns (left for
theta > 0, right for theta < 0, none for 0) followed by ``ceil(r / 0.25)`` forward
steps. The ceilings make the agent turn at least theta and travel at least r, as the
paper specifies; they are taken with a 1e-9 tolerance so that floating-point noise
(``pi/6`` is 30.000000000000004 degrees) does not add a whole primitive step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from compassnav.decision.actions import PolarAction
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Observation, Pose, PrimitiveAction, wrap_angle

_EPS = 1e-9


def _ceil(x: float) -> int:
    return max(0, int(math.ceil(x - _EPS)))


def translate(action: PolarAction, turn_deg: float = 30.0, forward_step: float = 0.25) -> list[PrimitiveAction]:
    """Algorithm 1 (TranslateAction): the primitive sequence for one polar action.

    Defaults are the paper's primitives (turn 30 deg, move_forward 0.25 m). ``theta`` is
    normalised to (-pi, pi] by :class:`PolarAction`, so 4 rad turns right, not left.
    """
    if turn_deg <= 0 or forward_step <= 0:
        raise ValueError(f"turn_deg and forward_step must be positive, got {turn_deg}, {forward_step}")
    theta = wrap_angle(action.theta)
    total_degrees = abs(math.degrees(theta))
    if theta > 0:
        turns = [PrimitiveAction.TURN_LEFT] * _ceil(total_degrees / turn_deg)
    elif theta < 0:
        turns = [PrimitiveAction.TURN_RIGHT] * _ceil(total_degrees / turn_deg)
    else:
        turns = []
    forwards = [PrimitiveAction.MOVE_FORWARD] * _ceil(action.r / forward_step)
    return turns + forwards


def num_primitive_steps(action: PolarAction, turn_deg: float = 30.0, forward_step: float = 0.25) -> int:
    """The action's cost in primitive steps, ceil(|theta|/30deg) + ceil(r/0.25) (DESIGN.md)."""
    return len(translate(action, turn_deg, forward_step))


@dataclass
class Execution:
    """What happened when one polar action ran on a simulator."""

    primitives: list[PrimitiveAction]  # the primitives actually taken, in order
    collisions: int  # primitive steps the simulator reported as collisions
    num_steps: int  # len(primitives): the episode's step budget spent
    final_pose: Pose
    moved: float = 0.0  # metres actually travelled
    collided_steps: list[int] = field(default_factory=list)  # indices into primitives
    observation: Observation | None = None  # the observation after the last primitive
    truncated: bool = False  # stopped early by max_steps or stop_on_collision


def execute(
    sim: Simulator,
    action: PolarAction,
    turn_deg: float = 30.0,
    forward_step: float = 0.25,
    max_steps: int | None = None,
    stop_on_collision: bool = False,
) -> Execution:
    """Run ``translate(action)`` on ``sim`` one primitive at a time.

    Algorithm 1 executes the whole sequence, so by default a blocked forward step is
    counted and the remaining ones still run (habitat ObjectNav has sliding off: they
    collide again). ``max_steps`` truncates at an episode's remaining step budget;
    ``stop_on_collision`` stops after the first collision (an option for data
    generation, not the paper's behaviour). Turn steps are never turned into collisions.
    """
    plan = translate(action, turn_deg, forward_step)
    if max_steps is not None:
        plan_cut = plan[: max(0, int(max_steps))]
    else:
        plan_cut = plan
    taken: list[PrimitiveAction] = []
    collided: list[int] = []
    moved = 0.0
    obs: Observation | None = None
    stopped_early = False
    for prim in plan_cut:
        result = sim.step(prim)
        taken.append(prim)
        obs = result.observation
        moved += float(result.moved)
        if result.collided:
            collided.append(len(taken) - 1)
            if stop_on_collision:
                stopped_early = len(taken) < len(plan)
                break
    truncated = stopped_early or len(plan_cut) < len(plan)
    return Execution(taken, len(collided), len(taken), sim.pose, moved, collided, obs, truncated)


def dry_run(
    grid: NavigableGrid, pose: Pose, action: PolarAction, turn_deg: float = 30.0, forward_step: float = 0.25
) -> Pose:
    """Where ``translate(action)`` leaves the agent, traced on the navigable grid alone.

    The primitives turn by whole ``turn_deg`` steps and move whole ``forward_step`` steps,
    so the agent really ends ``ceil(r / 0.25) * 0.25`` metres along
    ``yaw + sign(theta) * ceil(|theta| / 30deg) * 30deg``, not at the nominal landing
    point. With sliding off (habitat ObjectNav) a blocked forward step stops at the wall
    and every later one collides in place, so the end point is the last free point of
    that straight segment (sampled every 1/8 cell). Renders nothing: this is how the
    oracle can score the point an action *reaches* at the cost of a grid lookup.
    """
    prims = translate(action, turn_deg, forward_step)
    turns = sum(1 for p in prims if p == PrimitiveAction.TURN_LEFT) - sum(1 for p in prims if p == PrimitiveAction.TURN_RIGHT)
    yaw = wrap_angle(pose.yaw + math.radians(turn_deg) * turns)
    dist = forward_step * sum(1 for p in prims if p == PrimitiveAction.MOVE_FORWARD)
    if dist <= 0.0:
        return Pose(pose.x, pose.y, yaw)
    step = grid.cell_size / 8.0
    n = int(math.ceil(dist / step))
    t = np.linspace(0.0, dist, n + 1)
    pts = np.stack([pose.x + t * math.cos(yaw), pose.y + t * math.sin(yaw)], axis=1)
    free = grid.is_navigable(pts)
    if free.all():
        return Pose(float(pts[-1, 0]), float(pts[-1, 1]), yaw)
    first = int(np.argmin(free))
    k = max(first - 1, 0)
    return Pose(float(pts[k, 0]), float(pts[k, 1]), yaw)
