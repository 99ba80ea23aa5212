"""The oracle-greedy agent: at every step take the candidate nearest to the goal.

It is the decision layer end to end (explored map -> APM -> oracle -> controller) and
the policy the GenData agent follows between branch points (paper App. C.2); the CLI
``compassnav decide`` and the reliability tests run it. Success follows the authors'
evaluation: min(geodesic, Euclidean) distance to the nearest goal view point below the
success distance (1 m), within the 500 primitive-step cap (FACTS.md).

The choice is the paper's GenData rule, "the action with the shortest distance" (App.
C.2), with three documented, configurable additions (:class:`GreedyConfig`) that keep
it from stalling on the embedded simulator: candidates are scored at the point they
really reach (exact grid kinematics), a visited-place penalty breaks ties and loops,
and an escape action (still an Algorithm 1 polar action) gets the agent out of dead
ends of the decision space. Measured on one ObjectNav episode in each of val houses
0-39 at 160x120: 29/40 (72.5%) with the pure rule, 40/40 with the additions.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from compassnav.decision.actions import TURN_AROUND_ID, Candidate, PolarAction
from compassnav.decision.apm import ActionProposalConfig, propose
from compassnav.decision.controller import Execution, dry_run, execute, translate
from compassnav.decision.explore_map import ExploredMap, ExploredMapConfig
from compassnav.decision.oracle import EpisodeOracle, optimal_id
from compassnav.sim.config import AgentConfig
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Observation, Pose


@dataclass
class GreedyConfig:
    """Episode limits (paper / authors' evaluation defaults) and the agent's choice rule.

    Primary criterion, always: the paper's GenData rule, "the action with the shortest
    distance" (App. C.2), scored at the point each action really reaches. Pure
    shortest-distance greedy stalls for good on ~1 episode in 4, though: Algorithm 1
    turns in whole 30-degree steps, so the agent ends up to 30 degrees off the ray the
    APM checked, runs into door jambs and rests against them, where every arrow it is
    offered is blocked (all "reach" the current position and tie with turning around);
    and with the goal beside it, outside both view cones, it oscillates between a few
    places. The additions below are the smallest departures that fix this:

    * ``exact_reach``: score the point the simulator's kinematics really reach;
    * ``visit_penalty`` / ``visit_radius``: a tie-breaker in metres, which changes the
      choice only between options whose distances differ by less than the penalty, i.e.
      where greedy has no real progress to offer;
    * ``escape`` / ``min_progress``: when two decisions in a row bring no progress, a
      short move along the best heading Algorithm 1 can reach.

    ``GreedyConfig(visit_penalty=0, escape=False, exact_reach=False)`` is the pure rule.
    """

    success_distance: float = 1.0  # metres to the nearest goal view point (paper: 1 m)
    # Score candidates by the point the controller really reaches (dry run on the grid:
    # whole 30-degree turns, whole 0.25 m steps, stop at walls) rather than the nominal
    # landing point; the nominal one can lie behind a door frame the agent's body hits.
    choose_by_reached: bool = True
    # Trace the reached point with the grid kinematics the embedded simulator moves by
    # (exact cell traversal, the simulator's sliding setting; ``Kinematics``) instead of
    # the sampled ``controller.dry_run``. After a blocked step the agent rests 1e-6 m from
    # a cell edge, and a diagonal move from there clips the corner of a blocked cell: the
    # simulator stops it at once, while samples every 1/8 cell step over the clip and
    # report a free move, so the agent retried the same blocked arrow to the step cap.
    exact_reach: bool = True
    # Added to the score of an action whose dry run hits a wall: an agent parked against a
    # door jamb can be blocked in every direction the candidates offer.
    collision_penalty: float = 0.0
    max_primitive_steps: int = 500  # episode cap in primitive steps (paper: 500)
    turn_deg: float = 30.0
    forward_step: float = 0.25
    apm: ActionProposalConfig = field(default_factory=ActionProposalConfig)
    explored: ExploredMapConfig = field(default_factory=ExploredMapConfig)
    # Visited-place penalty (anti-loop tie-breaker), metres added to a candidate's score
    # per earlier decision made within ``visit_radius`` of the point it reaches (the
    # current position counts: it is visited). The count grows with every return, so a
    # loop between a few places gets more expensive each round until an option that
    # leads somewhere new wins, and an action that leaves the agent where it stands
    # (blocked arrows, turning around) stops tying with real moves. Only used with
    # ``choose_by_reached`` (it needs the reached points).
    visit_penalty: float = 0.5
    # Metres: a reached point this close to an earlier decision position revisits it.
    # Below the APM's shortest arrow (r_min, 0.75 m) so that any arrow that really moves
    # the agent leaves its current place; two forward steps (0.5 m) by default.
    visit_radius: float = 0.5
    # Escape rule. When the previous decision brought the agent no closer to the goal
    # (it turned around, or ran into a wall) and the best candidate would not either, the
    # agent is in a dead end of the decision space: facing walls both ways (only "turn
    # around" offered), parked against a jamb that blocks every arrow, or the goal beside
    # it. Greedy would repeat the same few actions to the step cap. The agent then
    # executes the best *escape action* instead: of the polar actions (``apm.r_min``, the
    # shortest move the APM ever proposes; k x ``turn_deg``) along each heading whole
    # turns reach exactly, the best-scored one (goal distance of the point really reached
    # + visit penalty) that moves the agent at least half a forward step (less is a
    # wall-stop in place). It is an Algorithm 1 action and an oracle's choice, like the
    # GenData agent's recovery moves; the step records it in ``DecisionStep.escape``
    # with ``chosen_id = ESCAPE_ID``. Measured (val houses 0-39): 121 of 465 decisions,
    # mostly right after a turn-around that showed no way forward either.
    escape: bool = True
    # Metres of goal-distance decrease that count as progress for the escape rule: one
    # grid cell (5 cm), below which distance-field differences are discretisation.
    min_progress: float = 0.05
    # Consecutive no-progress decisions (up to the previous one) before the escape action
    # replaces a no-progress candidate. 1 = escape right after a fruitless turn-around;
    # measured on val houses 0-39: 1 -> 40/40 in 465 decisions, 2 -> 38/40, 3 -> 35/40.
    escape_after: int = 1


ESCAPE_ID = -1
"""``DecisionStep.chosen_id`` when the agent executed its escape action, not a candidate."""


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
    escape: PolarAction | None = None  # executed instead of a candidate (chosen_id = ESCAPE_ID)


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
    primitive-step cap, or after ``max_decisions``. Each decision takes the candidate
    with the lowest score (:class:`GreedyConfig`: reached goal distance + penalties;
    ties: lower id). If no candidate is reachable the agent turns around (id 0). The
    only way to look sideways is to move, so when the best option is a second
    turn-around in a row (the goal lies beside the agent, outside both view cones) the
    agent takes its best moving candidate instead; and when that still brings no
    progress after a decision that brought none, it executes the escape action.
    """
    cfg = config or GreedyConfig()
    obs = sim.reset(episode)
    oracle = EpisodeOracle(sim.navgrid, episode.goal_view_points, cache)
    emap = ExploredMap.for_navgrid(sim.navgrid, cfg.explored)
    used = 0
    k = 0
    last: int | None = None
    visited: list[tuple[float, float]] = []  # decision positions, for the visit penalty
    kin = grid_kinematics(sim, cfg) if cfg.exact_reach else None
    stalled = 0  # consecutive decisions, up to the previous one, that brought no progress
    while max_decisions is None or k < max_decisions:
        pose = sim.pose
        if goal_distance(sim, oracle, pose) < cfg.success_distance or used >= cfg.max_primitive_steps:
            return
        visited.append((pose.x, pose.y))
        emap.update(obs.depth, sim.intrinsics, sim.camera_height, pose)
        cands = propose(obs.depth, sim.intrinsics, sim.camera_height, pose, emap, cfg.apm)
        dists = oracle.annotate(cands, pose)
        ends = reached_ends(sim, cands, pose, cfg, kin)
        reached = [float(d) if math.isfinite(d) else None for d in oracle.distance(np.array([[e.x, e.y] for e in ends]))]
        best = optimal_id(cands, dists)
        score = _scores(cands, pose, ends, reached, cfg, visited) if cfg.choose_by_reached else dists
        chosen = optimal_id(cands, score)
        if chosen is None:
            chosen = TURN_AROUND_ID
        if chosen == TURN_AROUND_ID and last == TURN_AROUND_ID:
            moving = [c for c in cands[1:] if score[c.id] is not None]
            if moving:
                chosen = min(moving, key=lambda c: (score[c.id], c.id)).id
        escape: PolarAction | None = None
        here = float(oracle.distance(np.array([[pose.x, pose.y]]))[0])
        progress = reached[chosen] is not None and reached[chosen] < here - cfg.min_progress
        if cfg.escape and cfg.choose_by_reached and stalled >= cfg.escape_after and not progress:
            escape = _escape_action(sim, oracle, pose, cfg, kin, visited)
        last = chosen
        action = escape if escape is not None else cands[chosen].action
        ex = execute(sim, action, cfg.turn_deg, cfg.forward_step, max_steps=cfg.max_primitive_steps - used)
        used += ex.num_steps
        gained = float(oracle.distance(np.array([[ex.final_pose.x, ex.final_pose.y]]))[0]) < here - cfg.min_progress
        stalled = 0 if gained else stalled + 1
        if escape is not None:
            chosen = ESCAPE_ID
        yield DecisionStep(k, pose, obs, cands, dists, reached, best, chosen, ex, used, escape)
        obs = ex.observation if ex.observation is not None else sim.observe()
        k += 1


def grid_kinematics(sim: Simulator, cfg: GreedyConfig) -> Kinematics:
    """Grid kinematics on ``sim``'s navigable grid with ``sim``'s agent (its radius and
    sliding setting when it exposes a ``config.agent``, else the habitat ObjectNav
    defaults) and the primitive sizes of ``cfg``."""
    agent = getattr(getattr(sim, "config", None), "agent", None)
    sliding = agent.allow_sliding if isinstance(agent, AgentConfig) else AgentConfig().allow_sliding
    radius = agent.radius if isinstance(agent, AgentConfig) else AgentConfig().radius
    return Kinematics(sim.navgrid, AgentConfig(radius=radius, forward_step=cfg.forward_step, turn_deg=cfg.turn_deg, allow_sliding=sliding))


def reached_ends(
    sim: Simulator, cands: list[Candidate], pose: Pose, cfg: GreedyConfig, kin: Kinematics | None = None
) -> list[Pose]:
    """The pose each candidate leaves the agent in: Algorithm 1's primitives replayed on
    the navigable grid with exact kinematics (``kin``, built from ``sim`` when omitted
    and ``cfg.exact_reach``), else with ``controller.dry_run``. Renders nothing; falls
    back to the dry run if ``pose`` is off the grid."""
    if kin is None and cfg.exact_reach:
        kin = grid_kinematics(sim, cfg)
    out: list[Pose] = []
    for c in cands:
        end: Pose | None = None
        if kin is not None:
            try:
                end = pose
                for prim in translate(c.action, cfg.turn_deg, cfg.forward_step):
                    end = kin.step(end, prim)[0]
            except ValueError:
                end = None
        out.append(end if end is not None else dry_run(sim.navgrid, pose, c.action, cfg.turn_deg, cfg.forward_step))
    return out


def _displacement(a: Pose, b: Pose) -> float:
    return math.hypot(b.x - a.x, b.y - a.y)


def _escape_action(
    sim: Simulator,
    oracle: EpisodeOracle,
    pose: Pose,
    cfg: GreedyConfig,
    kin: Kinematics | None,
    visited: list[tuple[float, float]],
) -> PolarAction | None:
    """The escape action (see ``GreedyConfig.escape``): of the moves of length ``r_min``
    along every heading whole ``turn_deg`` turns reach, the best-scored one that leaves
    the agent's place; ``None`` if none does."""
    n = max(1, int(round(360.0 / cfg.turn_deg)))
    # k turns left for k <= n/2, else n - k turns right: each heading by its fewest turns.
    thetas = [math.radians(cfg.turn_deg) * (k if k <= n // 2 else k - n) for k in range(n)]
    actions = [PolarAction(cfg.apm.r_min, t) for t in thetas]
    probes = [Candidate(i, a, a.landing(pose), False) for i, a in enumerate(actions)]
    ends = reached_ends(sim, probes, pose, cfg, kin)
    dist = oracle.distance(np.array([[e.x, e.y] for e in ends]))
    reached = [float(d) if math.isfinite(d) else None for d in dist]
    score = _scores(probes, pose, ends, reached, cfg, visited)
    moving = [(sc, i) for i, (sc, e) in enumerate(zip(score, ends, strict=True))
              if sc is not None and _displacement(pose, e) >= cfg.forward_step / 2]
    return actions[min(moving)[1]] if moving else None


def _scores(
    cands: list[Candidate],
    pose: Pose,
    ends: list[Pose],
    reached: list[float | None],
    cfg: GreedyConfig,
    visited: list[tuple[float, float]] | None = None,
) -> list[float | None]:
    """Each candidate's score: the goal distance of the point it really reaches (``ends``),
    plus the collision penalty if it stops short of its whole forward steps, plus the
    visit penalty per earlier decision position within ``visit_radius`` of that point
    (``None`` = unreachable)."""
    seen = np.asarray(visited if visited else np.zeros((0, 2)), dtype=np.float64).reshape(-1, 2)
    out: list[float | None] = []
    for c, end, d in zip(cands, ends, reached, strict=True):
        if d is None:
            out.append(None)
            continue
        asked = cfg.forward_step * math.ceil(c.r / cfg.forward_step - 1e-9)
        hit = math.hypot(end.x - pose.x, end.y - pose.y) < asked - 1e-3
        score = d + (cfg.collision_penalty if hit else 0.0)
        if cfg.visit_penalty > 0.0 and len(seen):
            visits = int(np.count_nonzero(np.hypot(seen[:, 0] - end.x, seen[:, 1] - end.y) < cfg.visit_radius))
            score += cfg.visit_penalty * visits
        out.append(score)
    return out


@dataclass
class EpisodeOutcome:
    success: bool
    final_distance: float
    decisions: int
    primitive_steps: int
    collisions: int
    escapes: int = 0  # decisions that executed the escape action


def evaluate_oracle_greedy(
    sim: Simulator, episode: Episode, config: GreedyConfig | None = None, cache: DistanceFieldCache | None = None
) -> EpisodeOutcome:
    """Run a whole episode and report success (within the success distance at the end)."""
    cfg = config or GreedyConfig()
    decisions = steps = collisions = escapes = 0
    for rec in run_oracle_greedy(sim, episode, None, cfg, cache):
        decisions += 1
        escapes += int(rec.escape is not None)
        steps = rec.steps_used
        collisions += rec.execution.collisions
    oracle = EpisodeOracle(sim.navgrid, episode.goal_view_points, cache)
    d = goal_distance(sim, oracle, sim.pose)
    return EpisodeOutcome(bool(d < cfg.success_distance), d if math.isfinite(d) else math.inf, decisions, steps, collisions, escapes)
