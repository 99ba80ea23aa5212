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

from compassnav.decision.actions import PolarAction
from compassnav.sim.config import AgentConfig
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Observation, Pose, PrimitiveAction, wrap_angle

_EPS = 1e-9


def _ceil(x: float) -> int:
    return max(0, int(math.ceil(x - _EPS)))


def translate(action: PolarAction, agent: AgentConfig | None = None) -> list[PrimitiveAction]:
    """Algorithm 1 (TranslateAction): the primitive sequence for one polar action.

    Turn and step sizes are ``agent``'s (the simulator's ``kinematics.config``; the paper's
    30 deg / 0.25 m, :class:`AgentConfig`'s defaults, when omitted). ``theta`` is normalised
    to (-pi, pi] by :class:`PolarAction`, so 4 rad turns right, not left.
    """
    agent = agent if agent is not None else AgentConfig()
    theta = wrap_angle(action.theta)
    turns = _ceil(abs(math.degrees(theta)) / agent.turn_deg)
    turn = PrimitiveAction.TURN_LEFT if theta > 0 else PrimitiveAction.TURN_RIGHT
    forwards = [PrimitiveAction.MOVE_FORWARD] * _ceil(action.r / agent.forward_step)
    return [turn] * turns + forwards


def num_primitive_steps(action: PolarAction, agent: AgentConfig | None = None) -> int:
    """The action's cost in primitive steps, ceil(|theta|/turn) + ceil(r/step)
    (docs/architecture.md, "Primitive actions and their cost")."""
    return len(translate(action, agent))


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


def _plan(sim: Simulator, action: PolarAction, max_steps: int | None) -> tuple[list[PrimitiveAction], bool]:
    plan = translate(action, sim.kinematics.config)
    cut = plan if max_steps is None else plan[: max(0, int(max_steps))]
    return cut, len(cut) < len(plan)


def execute(
    sim: Simulator, action: PolarAction, max_steps: int | None = None, stop_on_collision: bool = False
) -> Execution:
    """Run ``translate(action)`` on ``sim`` one primitive at a time, with the simulator's
    own turn and step sizes (``sim.kinematics.config``).

    Algorithm 1 executes the whole sequence, so by default a blocked forward step is
    counted and the remaining ones still run (with sliding off they collide again).
    ``max_steps`` truncates at an episode's remaining step budget; ``stop_on_collision``
    stops after the first collision (an option, not the paper's behaviour). Turn steps are
    never collisions.
    """
    plan, truncated = _plan(sim, action, max_steps)
    taken: list[PrimitiveAction] = []
    collided: list[int] = []
    moved = 0.0
    obs: Observation | None = None
    for prim in plan:
        result = sim.step(prim)
        taken.append(prim)
        obs = result.observation
        moved += float(result.moved)
        if result.collided:
            collided.append(len(taken) - 1)
            if stop_on_collision:
                truncated = truncated or len(taken) < len(plan)
                break
    return Execution(taken, len(collided), len(taken), sim.pose, moved, collided, obs, truncated)


def replay(sim: Simulator, action: PolarAction, max_steps: int | None = None) -> Execution:
    """:func:`execute` without stepping or rendering the simulator: the primitives run on
    ``sim.kinematics`` (which the protocol promises ``sim.step`` moves by) from ``sim.pose``.
    Poses, collisions and step counts equal :func:`execute`'s; the simulator stays where it
    was and ``observation`` is None: the caller renders the final pose
    (``sim.reset_to(sim.scene_id, final_pose)``) only if it needs that frame."""
    plan, truncated = _plan(sim, action, max_steps)
    kin = sim.kinematics
    pose, moved, collided = sim.pose, 0.0, []
    for k, prim in enumerate(plan):
        pose, hit, m = kin.step(pose, prim)
        moved += m
        if hit:
            collided.append(k)
    return Execution(plan, len(collided), len(plan), pose, moved, collided, None, truncated)


def dry_run(kinematics: Kinematics, pose: Pose, action: PolarAction) -> Pose:
    """Where ``translate(action)`` leaves the agent, traced on ``kinematics`` alone.

    This is the one place that predicts where an action ends: Algorithm 1's primitives are
    replayed on :class:`~compassnav.sim.kinematics.Kinematics`, the motion the simulator
    itself moves by (``sim.kinematics``: exact cell traversal, so a diagonal step that
    clips the corner of a blocked cell is stopped; sliding as its config says). The agent
    thus ends where the simulator puts it, bit for bit, not at the nominal landing point:
    whole turns, whole forward steps, stopped at walls. Renders nothing, so the oracle and
    the greedy policy can score the point an action *reaches* at the cost of a few grid
    lookups. A pose off the grid (which the simulator never produces) only turns.
    """
    end = pose
    for prim in translate(action, kinematics.config):
        try:
            end = kinematics.step(end, prim)[0]
        except ValueError:  # off the grid: moves are impossible, turns still apply
            if prim != PrimitiveAction.MOVE_FORWARD:
                sign = 1.0 if prim == PrimitiveAction.TURN_LEFT else -1.0
                end = Pose(end.x, end.y, wrap_angle(end.yaw + sign * kinematics.turn))
    return end
