"""The oracle-greedy agent on the episode loop, and a summary of a whole rollout.

``compassnav decide``, the reliability tests and the benchmarks run this; GenData runs the
same :class:`~compassnav.decision.greedy.GreedyPolicy` wrapped in its recorder.
"""

from __future__ import annotations

from dataclasses import dataclass

from compassnav.config import StrictModel
from compassnav.decision.config import GreedyPolicyConfig
from compassnav.decision.greedy import GreedyPolicy
from compassnav.rollout.runner import EpisodeRunner, Outcome, Rollout, RolloutConfig
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode


class OracleAgentConfig(StrictModel):
    """The loop (perception, budget) and the oracle-greedy choice rule."""

    rollout: RolloutConfig = RolloutConfig()
    policy: GreedyPolicyConfig = GreedyPolicyConfig()


def greedy_policy(runner: EpisodeRunner, oracle, policy: GreedyPolicyConfig) -> GreedyPolicy:
    """The greedy policy for the runner's loaded scene: it predicts with the simulator's own
    kinematics and escapes with the APM's shortest move (``r_min``)."""
    return GreedyPolicy(policy, runner.sim.kinematics, oracle.distance, runner.config.apm.r_min)


def oracle_greedy(sim: Simulator, episode: Episode, config: OracleAgentConfig | None = None,
                  fields: DistanceFieldCache | None = None, max_decisions: int | None = None) -> Rollout:
    """A rollout of the oracle-greedy agent on ``episode`` (iterate it for the decisions)."""
    cfg = config if config is not None else OracleAgentConfig()
    runner = EpisodeRunner(sim, cfg.rollout, fields)
    oracle = runner.oracle(episode)
    return runner.rollout(episode, greedy_policy(runner, oracle, cfg.policy), oracle, max_decisions=max_decisions)


@dataclass
class RolloutSummary:
    """A finished rollout in numbers."""

    outcome: Outcome
    success: bool
    spl: float
    soft_spl: float
    distance_to_goal: float
    path_length: float
    decisions: int
    primitive_steps: int
    collisions: int
    escapes: int  # decisions that executed an escape move
    escape_steps: int  # primitive steps those took


def summarize(rollout: Rollout) -> RolloutSummary:
    """Run ``rollout`` to its end and summarise it."""
    collisions = escapes = escape_steps = 0
    for step in rollout:
        collisions += step.execution.collisions
        if step.choice.escape:
            escapes += 1
            escape_steps += step.execution.num_steps
    m = rollout.measures
    assert rollout.outcome is not None
    return RolloutSummary(rollout.outcome, bool(m["success"]), m["spl"], m["soft_spl"], m["distance_to_goal"],
                          m["path_length"], rollout.decisions, rollout.steps_used, collisions, escapes, escape_steps)
