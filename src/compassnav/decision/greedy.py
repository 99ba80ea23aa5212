"""The oracle-greedy agent: at every step take the candidate nearest to the goal.

It is the decision layer end to end (explored map -> APM -> oracle -> controller) and
the policy the GenData agent follows between branch points (paper App. C.2); the CLI
``compassnav decide`` and the reliability tests run it. Success follows the authors'
evaluation: min(geodesic, Euclidean) distance to the nearest goal view point below the
success distance (1 m), within the 500 primitive-step cap (FACTS.md).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from compassnav.decision.actions import TURN_AROUND_ID, Candidate
from compassnav.decision.apm import ActionProposalConfig, propose
from compassnav.decision.controller import Execution, dry_run, execute
from compassnav.decision.explore_map import ExploredMap, ExploredMapConfig
from compassnav.decision.oracle import EpisodeOracle, optimal_id
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Observation, Pose


@dataclass
class GreedyConfig:
    """Episode limits (paper / authors' evaluation defaults)."""

    success_distance: float = 1.0  # metres to the nearest goal view point (paper: 1 m)
    # Score candidates by the point the controller really reaches (dry run on the grid:
    # whole 30-degree turns, whole 0.25 m steps, stop at walls) rather than the nominal
    # landing point; the nominal one can lie behind a door frame the agent's body hits.
    choose_by_reached: bool = True
    # Added to the score of an action whose dry run hits a wall: an agent parked against a
    # door jamb can be blocked in every direction the candidates offer.
    collision_penalty: float = 0.0
    max_primitive_steps: int = 500  # episode cap in primitive steps (paper: 500)
    turn_deg: float = 30.0
    forward_step: float = 0.25
    apm: ActionProposalConfig = field(default_factory=ActionProposalConfig)
    explored: ExploredMapConfig = field(default_factory=ExploredMapConfig)


@dataclass
class DecisionStep:
    """One decision: what the agent saw, was offered, and did."""

    step: int
    pose: Pose
    observation: Observation
    candidates: list[Candidate]
    distances: list[float | None]  # from the nominal landing points (the paper's annotation)
    reached_distances: list[float | None]  # from the points the controller reaches
    optimal_id: int | None  # argmin of ``distances``
    chosen_id: int
    execution: Execution
    steps_used: int  # primitive steps spent after this decision


def goal_distance(sim: Simulator, oracle: EpisodeOracle, pose: Pose) -> float:
    """min(geodesic, Euclidean) metres from ``pose`` to the nearest goal view point."""
    p = np.array([[pose.x, pose.y]])
    geo = float(oracle.distance(p)[0])
    euc = float(np.min(np.hypot(*(oracle.goal_points - p).T)))
    return min(geo, euc)


def run_oracle_greedy(
    sim: Simulator,
    episode: Episode,
    max_decisions: int | None = None,
    config: GreedyConfig | None = None,
    cache: DistanceFieldCache | None = None,
) -> Iterator[DecisionStep]:
    """Reset ``sim`` to ``episode`` and yield one :class:`DecisionStep` per decision.

    Stops when the agent is within the success distance (before deciding), at the
    primitive-step cap, or after ``max_decisions``. If no candidate is reachable the
    agent turns around (id 0). The only way to look sideways is to move, so when the best
    option is a second turn-around in a row (the goal lies beside the agent, outside both
    view cones) the agent takes its best moving candidate instead: without this rule
    greedy on distance turns around forever.
    """
    cfg = config or GreedyConfig()
    obs = sim.reset(episode)
    oracle = EpisodeOracle(sim.navgrid, episode.goal_view_points, cache)
    emap = ExploredMap.for_navgrid(sim.navgrid, cfg.explored)
    used = 0
    k = 0
    last: int | None = None
    while max_decisions is None or k < max_decisions:
        pose = sim.pose
        if goal_distance(sim, oracle, pose) < cfg.success_distance or used >= cfg.max_primitive_steps:
            return
        emap.update(obs.depth, sim.intrinsics, sim.camera_height, pose)
        cands = propose(obs.depth, sim.intrinsics, sim.camera_height, pose, emap, cfg.apm)
        dists = oracle.annotate(cands, pose)
        reached = oracle.annotate(cands, pose, reached_by=sim.navgrid)
        best = optimal_id(cands, dists)
        score = _scores(sim, cands, pose, reached, cfg) if cfg.choose_by_reached else dists
        chosen = optimal_id(cands, score)
        if chosen is None:
            chosen = TURN_AROUND_ID
        if chosen == TURN_AROUND_ID and last == TURN_AROUND_ID:
            moving = [c for c in cands[1:] if score[c.id] is not None]
            if moving:
                chosen = min(moving, key=lambda c: (score[c.id], c.id)).id
        last = chosen
        ex = execute(sim, cands[chosen].action, cfg.turn_deg, cfg.forward_step, max_steps=cfg.max_primitive_steps - used)
        used += ex.num_steps
        yield DecisionStep(k, pose, obs, cands, dists, reached, best, chosen, ex, used)
        obs = ex.observation if ex.observation is not None else sim.observe()
        k += 1


def _scores(sim: Simulator, cands: list[Candidate], pose: Pose, reached: list[float | None], cfg: GreedyConfig) -> list[float | None]:
    out: list[float | None] = []
    for c, d in zip(cands, reached, strict=True):
        if d is None:
            out.append(None)
            continue
        end = dry_run(sim.navgrid, pose, c.action, cfg.turn_deg, cfg.forward_step)
        asked = cfg.forward_step * math.ceil(c.r / cfg.forward_step - 1e-9)
        hit = math.hypot(end.x - pose.x, end.y - pose.y) < asked - 1e-3
        out.append(d + (cfg.collision_penalty if hit else 0.0))
    return out


@dataclass
class EpisodeOutcome:
    success: bool
    final_distance: float
    decisions: int
    primitive_steps: int
    collisions: int


def evaluate_oracle_greedy(
    sim: Simulator, episode: Episode, config: GreedyConfig | None = None, cache: DistanceFieldCache | None = None
) -> EpisodeOutcome:
    """Run a whole episode and report success (within the success distance at the end)."""
    cfg = config or GreedyConfig()
    decisions = steps = collisions = 0
    for rec in run_oracle_greedy(sim, episode, None, cfg, cache):
        decisions += 1
        steps = rec.steps_used
        collisions += rec.execution.collisions
    oracle = EpisodeOracle(sim.navgrid, episode.goal_view_points, cache)
    d = goal_distance(sim, oracle, sim.pose)
    return EpisodeOutcome(bool(d < cfg.success_distance), d if math.isfinite(d) else math.inf, decisions, steps, collisions)
