"""The one episode loop and the one set of measures.

:class:`EpisodeRunner` runs any :class:`~compassnav.decision.choice.Chooser` over an
episode (perceive -> choose -> execute -> record; :func:`perceive_step` is its perceive, shared
with the server's sessions); :mod:`.measures` defines distance to
goal, success, path length, SPL and soft SPL once, in habitat-lab's reset/update shape.
:func:`oracle_greedy` is the oracle-greedy agent on that loop (``compassnav decide``,
the reliability tests, GenData's root trajectory). :mod:`.stop_rule` is the oracle stop's
rule (within the success distance, a goal instance visible), for the oracle Stop Agent and
the labels of GenData's stop samples.
"""

from compassnav.rollout.measures import (
    SPL,
    DistanceToGoal,
    EpisodeState,
    GeodesicDistanceToGoal,
    Measure,
    Measures,
    PathLength,
    SoftSPL,
    Success,
    default_measures,
    mean_measures,
    within_success_distance,
)
from compassnav.rollout.oracle_agent import (
    OracleAgentConfig,
    RolloutSummary,
    oracle_greedy,
    summarize,
)
from compassnav.rollout.perception import Perception, perceive_step
from compassnav.rollout.runner import EpisodeRunner, Outcome, Rollout, RolloutConfig, Start
from compassnav.rollout.stop_rule import MIN_GOAL_PIXELS, goal_visible, oracle_stops

__all__ = [
    "MIN_GOAL_PIXELS",
    "SPL",
    "DistanceToGoal",
    "GeodesicDistanceToGoal",
    "EpisodeRunner",
    "EpisodeState",
    "Measure",
    "Measures",
    "OracleAgentConfig",
    "Outcome",
    "PathLength",
    "Perception",
    "Rollout",
    "RolloutConfig",
    "RolloutSummary",
    "SoftSPL",
    "Start",
    "Success",
    "default_measures",
    "goal_visible",
    "mean_measures",
    "oracle_greedy",
    "oracle_stops",
    "perceive_step",
    "summarize",
    "within_success_distance",
]
