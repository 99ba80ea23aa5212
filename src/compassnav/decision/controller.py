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
from compassnav.sim.config import AgentConfig, SimConfig
from compassnav.sim.kinematics import Kinematics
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


def grid_kinematics(
    grid: NavigableGrid, agent: AgentConfig | None = None, turn_deg: float = 30.0, forward_step: float = 0.25
) -> Kinematics:
    """The embedded simulator's kinematics on ``grid`` for an agent of ``agent``'s radius and
    sliding setting (habitat ObjectNav defaults when omitted) with the given primitive sizes."""
    base = agent if agent is not None else AgentConfig()
    return Kinematics(grid, AgentConfig(radius=base.radius, forward_step=forward_step, turn_deg=turn_deg,
                                        allow_sliding=base.allow_sliding))


def dry_run(
    grid: NavigableGrid,
    pose: Pose,
    action: PolarAction,
    turn_deg: float = 30.0,
    forward_step: float = 0.25,
    agent: AgentConfig | None = None,
    kinematics: Kinematics | None = None,
) -> Pose:
    """Where ``translate(action)`` leaves the agent, traced on the navigable grid alone.

    This is the one place that predicts where an action ends: Algorithm 1's primitives are
    replayed on :class:`~compassnav.sim.kinematics.Kinematics`, the code the embedded
    simulator itself moves by (exact cell traversal, so a diagonal step that clips the
    corner of a blocked cell is stopped, as in the simulator; sliding as ``agent`` says,
    off by default like habitat ObjectNav). The agent thus ends where the simulator puts
    it, bit for bit, not at the nominal landing point: whole 30-degree turns, whole 0.25 m
    steps, stopped at walls. Renders nothing, so the oracle and the greedy policy can
    score the point an action *reaches* at the cost of a few grid lookups. Pass
    ``kinematics`` (its turn and step sizes win) to reuse one across calls. A pose off
    the grid (which the simulator never produces) only turns: it cannot move.
    """
    kin = kinematics if kinematics is not None else grid_kinematics(grid, agent, turn_deg, forward_step)
    end = pose
    for prim in translate(action, kin.config.turn_deg, kin.config.forward_step):
        try:
            end = kin.step(end, prim)[0]
        except ValueError:  # off the grid: moves are impossible, turns still apply
            if prim != PrimitiveAction.MOVE_FORWARD:
                end = Pose(end.x, end.y, wrap_angle(end.yaw + (kin.turn if prim == PrimitiveAction.TURN_LEFT else -kin.turn)))
    return end


# ------------------------------------------------------------ the simulator's motion
def _sim_config(sim: Simulator) -> SimConfig | None:
    cfg = getattr(sim, "config", None)
    return cfg if isinstance(cfg, SimConfig) else None


def sim_success_distance(sim: Simulator) -> float:
    """The success radius of ``sim``: its ``config.success_distance`` when it carries a
    :class:`SimConfig`, else the default (the paper's 1 m)."""
    cfg = _sim_config(sim)
    return (cfg if cfg is not None else SimConfig()).success_distance


def sim_kinematics(sim: Simulator) -> Kinematics:
    """The motion of ``sim``'s agent in its loaded scene, the one source of the turn and
    forward-step sizes: the simulator's own ``kinematics`` when it exposes one for its
    current grid (the procedural backend), else kinematics on its grid with its
    ``config.agent`` (habitat ObjectNav defaults when it carries no :class:`SimConfig`)."""
    kin = getattr(sim, "kinematics", None)
    if isinstance(kin, Kinematics) and kin.grid is sim.navgrid:
        return kin
    cfg = _sim_config(sim)
    return Kinematics(sim.navgrid, cfg.agent if cfg is not None else AgentConfig())
