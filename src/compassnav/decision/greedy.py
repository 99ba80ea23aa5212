"""The oracle-greedy policy: at every decision take the candidate nearest to the goal.

This module is the one place the oracle's step choice lives (:class:`GreedyPolicy`:
given the candidates, their annotated distances, where each really ends and the visit
history, which candidate or escape move to execute). ``compassnav decide``, the
reliability tests (:func:`run_oracle_greedy`) and the GenData agent
(``compassnav.data.gendata``) all follow it. Success follows the authors' evaluation:
min(geodesic, Euclidean) distance to the nearest goal view point below the success
distance (1 m), within the 500 primitive-step cap (FACTS.md).

The choice is the paper's GenData rule, "the action with the shortest distance" (App.
C.2), with three documented, configurable additions (:class:`GreedyPolicyConfig`) that
keep it from stalling on the embedded simulator: candidates are scored at the point
they really reach (``controller.dry_run``, the simulator's own kinematics), a
visited-place penalty breaks ties and loops, and an escape move (still an Algorithm 1
polar action) gets the agent out of dead ends of the decision space. The labels the
data carry are unaffected: distances at the nominal landing points, optimal_id = argmin.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import Field

from compassnav.config import StrictModel
from compassnav.decision.actions import TURN_AROUND_ID, Candidate, PolarAction
from compassnav.decision.apm import ActionProposalConfig, propose
from compassnav.decision.controller import (
    Execution,
    dry_run,
    execute,
    sim_kinematics,
    sim_success_distance,
)
from compassnav.decision.explore_map import ExploredMap, ExploredMapConfig
from compassnav.decision.oracle import EpisodeOracle, optimal_id
from compassnav.sim.config import SimConfig
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Observation, Pose

ESCAPE_ID = -1
"""``chosen_id`` of a decision that executed the escape move instead of a candidate."""


class GreedyPolicyConfig(StrictModel):
    """The oracle-greedy choice rule (``greedy:`` in a GenData config).

    Primary criterion, always: "the action with the shortest distance" (App. C.2), scored
    at the point each action really reaches. Pure shortest-distance greedy stalls for good
    on ~1 episode in 4: Algorithm 1 turns in whole 30-degree steps, so the agent ends up
    to 30 degrees off the ray the APM checked, runs into door jambs and rests against
    them, where every arrow it is offered is blocked; and with the goal beside it,
    outside both view cones, it oscillates between a few places. The fields below are the
    smallest departures that fix this. ``choose_by_reached=False, visit_penalty=0,
    escape="none"`` is the pure rule (29/40 val episodes, 72.5%).

    The escape defaults were chosen by measurement (GenData root trajectories, 160x120,
    four sets of 40 val episodes: 4/scene in houses 0-9, 1/scene in houses 0-39 and 40-79,
    2/scene in houses 60-79; SR, SPL, escape decisions / their primitive steps per set):

    * ``polar`` + ``stall`` + visit penalty 0.5 (default, ``compassnav decide``'s rule):
      160/160, SPL 0.71-0.77, 103-129 escapes / 626-816 steps;
    * ``primitive`` + ``turn_twice`` + no visit penalty (the former GenData rule):
      158/160, SPL 0.75-0.79, 78-96 escapes / 489-579 steps;
    * ``primitive`` + ``stall`` + 0.5: 79/80 on the first two sets; ``polar`` +
      ``turn_twice`` + 0.5: 80/80 but SPL 0.58-0.62; ``escape="none"``: 69/80.

    Success rate decides (the issues ask for >= 95%), so the polar escape stays; the
    former GenData rule is one config away for shorter paths.
    """

    choose_by_reached: bool = Field(
        True, description="score the point each action really reaches (dry run), not its nominal landing point"
    )
    collision_penalty: float = Field(
        0.0, ge=0.0, description="metres added to an action whose dry run stops at a wall before its last step"
    )
    visit_penalty: float = Field(
        0.5, ge=0.0, description="metres added per earlier decision position within visit_radius of the reached point: "
        "a tie-breaker that makes loops dearer each round and stops blocked arrows tying with real moves",
    )
    visit_radius: float = Field(
        0.5, gt=0.0, description="metres; below the APM's shortest arrow (r_min 0.75 m), two forward steps",
    )
    escape: Literal["polar", "primitive", "none"] = Field(
        "polar",
        description="dead-end escape: 'polar' = an r_min move along the best of the 360/turn_deg headings, "
        "scored with the visit penalty (measured best SR); 'primitive' = the former GenData recovery, "
        "1..escape_max_forward_steps steps along any turned heading, only if strictly closer; 'none'",
    )
    escape_trigger: Literal["stall", "turn_twice"] = Field(
        "stall",
        description="when to escape: 'stall' = the chosen candidate brings no progress after escape_after "
        "decisions without progress; 'turn_twice' = the old GenData rule, the best option is a second "
        "turn-around in a row",
    )
    escape_after: int = Field(
        1, ge=1, le=100, description="consecutive no-progress decisions before escaping (1 -> 40/40, 2 -> 38/40, 3 -> 35/40)",
    )
    min_progress: float = Field(
        0.05, ge=0.0, description="metres of goal-distance decrease that count as progress: one grid cell",
    )
    escape_max_forward_steps: int = Field(
        4, ge=1, le=40, description="'primitive' escape: longest move tried, in forward steps (4 x 0.25 = 1 m)",
    )


class GreedyConfig(StrictModel):
    """The episode cap (the paper's / authors' evaluation default) and the choice rule.

    What belongs to the simulator is not repeated here: the turn and forward-step sizes and
    the agent's radius and sliding come from the simulator the agent runs on
    (:func:`sim_kinematics`), the success distance from its ``SimConfig.success_distance``
    (:func:`sim_success_distance`). Build one with :meth:`for_sim` so the APM's
    agent-width check uses the simulator's agent radius too.
    """

    max_primitive_steps: int = Field(500, ge=1, description="episode cap in primitive steps (paper: 500)")
    apm: ActionProposalConfig = ActionProposalConfig()
    explored: ExploredMapConfig = ExploredMapConfig()
    policy: GreedyPolicyConfig = GreedyPolicyConfig()

    @classmethod
    def for_sim(cls, sim_config: SimConfig, **fields: object) -> GreedyConfig:
        """A config for an agent on a simulator built from ``sim_config``: the APM clears
        that agent's radius (unless ``fields`` gives an ``apm``)."""
        fields.setdefault("apm", ActionProposalConfig(agent_radius=sim_config.agent.radius))
        return cls.model_validate(fields)


@dataclass
class Choice:
    """What the policy decided at one decision point."""

    chosen_id: int  # a candidate id, or ESCAPE_ID
    action: PolarAction  # what to execute: the candidate's action or the escape move
    ends: list[Pose]  # where each candidate really ends (dry run)
    reached: list[float | None]  # goal distance at ``ends``
    candidate_id: int  # the candidate the rule picked (== chosen_id unless escaping)

    @property
    def escape(self) -> bool:
        return self.chosen_id == ESCAPE_ID


@dataclass
class PolicyState:
    """The history the policy's choice depends on (copied at a GenData branch point)."""

    visited: list[tuple[float, float]] = field(default_factory=list)  # decision positions
    stalled: int = 0  # consecutive decisions, up to the previous one, without progress
    last: int | None = None  # the previous decision's candidate id
    here: float = math.inf  # goal distance at the current decision


class GreedyPolicy:
    """The oracle-greedy step choice on one navigable grid and goal set.

    ``distance`` maps (N, 2) points to geodesic metres (inf = unreachable), e.g.
    ``EpisodeOracle.distance``; ``kinematics`` is the simulator's agent motion (so the
    dry runs are exact); ``escape_r`` is the escape move's length (the APM's ``r_min``,
    the shortest move it ever proposes). Call :meth:`choose` at each decision and
    :meth:`observed` with the pose the executed action left the agent in.
    """

    def __init__(self, cfg: GreedyPolicyConfig, kinematics: Kinematics,
                 distance: Callable[[np.ndarray], np.ndarray], escape_r: float, state: PolicyState | None = None) -> None:
        self.cfg = cfg
        self.kin = kinematics
        self.distance = distance
        self.escape_r = float(escape_r)
        self.state = state if state is not None else PolicyState()

    def snapshot(self) -> PolicyState:
        s = self.state
        return PolicyState(list(s.visited), s.stalled, s.last, s.here)

    def ends(self, pose: Pose, actions: list[PolarAction]) -> list[Pose]:
        return [dry_run(self.kin.grid, pose, a, kinematics=self.kin) for a in actions]

    def _dist(self, ends: list[Pose]) -> list[float | None]:
        if not ends:
            return []
        d = self.distance(np.array([[e.x, e.y] for e in ends], dtype=np.float64))
        return [float(v) if math.isfinite(v) else None for v in d]

    def choose(self, pose: Pose, cands: list[Candidate], distances: list[float | None]) -> Choice:
        """The candidate with the lowest score (reached goal distance + penalties; ties:
        lower id; none reachable: turn around). The only way to look sideways is to move,
        so a second turn-around in a row is replaced by the best moving candidate; and when
        that still brings no progress after ``escape_after`` decisions that brought none,
        the escape move replaces it (``chosen_id = ESCAPE_ID``)."""
        cfg, st = self.cfg, self.state
        if [c.id for c in cands] != list(range(len(cands))):  # scores are indexed by id below
            raise ValueError(f"candidate ids must be 0..{len(cands) - 1} in order, got {[c.id for c in cands]}")
        st.here = float(self.distance(np.array([[pose.x, pose.y]]))[0])
        st.visited.append((pose.x, pose.y))
        ends = self.ends(pose, [c.action for c in cands])
        reached = self._dist(ends)
        score = self._scores([c.action for c in cands], pose, ends, reached) if cfg.choose_by_reached else distances
        chosen = optimal_id(cands, score)
        if chosen is None:
            chosen = TURN_AROUND_ID
        turned_twice = chosen == TURN_AROUND_ID and st.last == TURN_AROUND_ID
        if turned_twice:
            moving = [c for c in cands[1:] if score[c.id] is not None]
            if moving:
                chosen = min(moving, key=lambda c: (score[c.id], c.id)).id
        progress = reached[chosen] is not None and reached[chosen] < st.here - cfg.min_progress
        if cfg.escape_trigger == "stall":
            stuck = st.stalled >= cfg.escape_after and not progress
        else:
            stuck = turned_twice
        escape = None
        if cfg.escape != "none" and cfg.choose_by_reached and stuck:
            escape = self._polar_escape(pose) if cfg.escape == "polar" else self._primitive_escape(pose)
        st.last = chosen
        if escape is not None:
            return Choice(ESCAPE_ID, escape, ends, reached, chosen)
        return Choice(chosen, cands[chosen].action, ends, reached, chosen)

    def observed(self, pose_after: Pose) -> None:
        """Update the no-progress counter with where the executed action left the agent."""
        st = self.state
        gained = float(self.distance(np.array([[pose_after.x, pose_after.y]]))[0]) < st.here - self.cfg.min_progress
        st.stalled = 0 if gained else st.stalled + 1

    # -- escape moves --------------------------------------------------------------------
    def _thetas(self) -> list[float]:
        """Every heading whole turns reach, each by its fewest turns (k left, n - k right)."""
        n = max(1, int(round(360.0 / self.kin.config.turn_deg)))
        return [math.radians(self.kin.config.turn_deg) * (k if k <= n // 2 else k - n) for k in range(n)]

    def _polar_escape(self, pose: Pose) -> PolarAction | None:
        """Of the ``escape_r`` moves along every heading, the best-scored one (reached goal
        distance + visit penalty) that moves the agent at least half a forward step (less
        is a wall-stop in place); None if none does."""
        actions = [PolarAction(self.escape_r, t) for t in self._thetas()]
        ends = self.ends(pose, actions)
        score = self._scores(actions, pose, ends, self._dist(ends))
        half = self.kin.config.forward_step / 2
        moving = [(sc, i) for i, (sc, e) in enumerate(zip(score, ends, strict=True))
                  if sc is not None and math.hypot(e.x - pose.x, e.y - pose.y) >= half]
        return actions[min(moving)[1]] if moving else None

    def _primitive_escape(self, pose: Pose) -> PolarAction | None:
        """The former GenData recovery: turn to any other heading and move 1 to
        ``escape_max_forward_steps`` steps; the move whose end is nearest the goal (ties:
        fewer primitives) if strictly closer than here, else None."""
        step = self.kin.config.forward_step
        turn = math.radians(self.kin.config.turn_deg)
        actions = [PolarAction(m * step, t) for t in self._thetas()[1:]
                   for m in range(1, self.cfg.escape_max_forward_steps + 1)]
        d = self._dist(self.ends(pose, actions))
        cost = [round(abs(a.theta) / turn) + round(a.r / step) for a in actions]
        options = [(v, c, i) for i, (v, c) in enumerate(zip(d, cost, strict=True)) if v is not None]
        if not options or min(options)[0] >= self.state.here - 1e-6:
            return None
        return actions[min(options)[2]]

    def _scores(self, actions: list[PolarAction], pose: Pose, ends: list[Pose],
                reached: list[float | None]) -> list[float | None]:
        """Reached goal distance, plus the collision penalty if the dry run stops short of
        its whole forward steps, plus the visit penalty per earlier decision position within
        ``visit_radius`` of the end point (``None`` = unreachable)."""
        cfg, step = self.cfg, self.kin.config.forward_step
        seen = np.asarray(self.state.visited or np.zeros((0, 2)), dtype=np.float64).reshape(-1, 2)
        out: list[float | None] = []
        for a, end, d in zip(actions, ends, reached, strict=True):
            if d is None:
                out.append(None)
                continue
            asked = step * math.ceil(a.r / step - 1e-9)
            hit = math.hypot(end.x - pose.x, end.y - pose.y) < asked - 1e-3
            score = d + (cfg.collision_penalty if hit else 0.0)
            if cfg.visit_penalty > 0.0 and len(seen):
                near = np.hypot(seen[:, 0] - end.x, seen[:, 1] - end.y) < cfg.visit_radius
                score += cfg.visit_penalty * int(np.count_nonzero(near))
            out.append(score)
        return out


# ---------------------------------------------------------------------------- episodes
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


def goal_distance(oracle: EpisodeOracle, pose: Pose) -> float:
    """min(geodesic, Euclidean) metres from ``pose`` to the nearest goal view point."""
    p = np.array([[pose.x, pose.y]])
    geo = float(oracle.distance(p)[0])
    euc = float(np.min(np.hypot(*(oracle.goal_points - p).T)))
    return min(geo, euc)


def reached_ends(sim: Simulator, cands: list[Candidate], pose: Pose, kin: Kinematics | None = None) -> list[Pose]:
    """The pose each candidate leaves the agent in (``controller.dry_run`` on the
    simulator's kinematics, or ``kin``; renders nothing)."""
    kin = kin if kin is not None else sim_kinematics(sim)
    return [dry_run(sim.navgrid, pose, c.action, kinematics=kin) for c in cands]


def run_oracle_greedy(
    sim: Simulator,
    episode: Episode,
    max_decisions: int | None = None,
    config: GreedyConfig | None = None,
    cache: DistanceFieldCache | None = None,
) -> Iterator[DecisionStep]:
    """Reset ``sim`` to ``episode`` and yield one :class:`DecisionStep` per decision of
    :class:`GreedyPolicy`; stops within the simulator's success distance (before deciding),
    at the primitive-step cap, or after ``max_decisions``. Turn and step sizes are the
    simulator's (:func:`sim_kinematics`): the policy predicts with the motion it executes."""
    obs = sim.reset(episode)
    oracle = EpisodeOracle(sim.navgrid, episode.goal_view_points, cache)
    yield from _decisions(sim, obs, oracle, max_decisions, config if config is not None else GreedyConfig())


def _decisions(sim: Simulator, obs: Observation, oracle: EpisodeOracle, max_decisions: int | None,
               cfg: GreedyConfig) -> Iterator[DecisionStep]:
    emap = ExploredMap.for_navgrid(sim.navgrid, cfg.explored)
    kin = sim_kinematics(sim)
    success_distance = sim_success_distance(sim)
    policy = GreedyPolicy(cfg.policy, kin, oracle.distance, cfg.apm.r_min)
    used = k = 0
    while max_decisions is None or k < max_decisions:
        pose = sim.pose
        if goal_distance(oracle, pose) < success_distance or used >= cfg.max_primitive_steps:
            return
        emap.update(obs.depth, sim.intrinsics, sim.camera_height, pose)
        cands = propose(obs.depth, sim.intrinsics, sim.camera_height, pose, emap, cfg.apm)
        dists = oracle.annotate(cands, pose)
        choice = policy.choose(pose, cands, dists)
        ex = execute(sim, choice.action, kin.config.turn_deg, kin.config.forward_step,
                     max_steps=cfg.max_primitive_steps - used)
        used += ex.num_steps
        policy.observed(ex.final_pose)
        yield DecisionStep(k, pose, obs, cands, dists, choice.reached, optimal_id(cands, dists), choice.chosen_id,
                           ex, used, choice.action if choice.escape else None)
        obs = ex.observation if ex.observation is not None else sim.observe()
        k += 1


@dataclass
class EpisodeOutcome:
    success: bool
    final_distance: float
    decisions: int
    primitive_steps: int
    collisions: int
    escapes: int = 0  # decisions that executed the escape move
    escape_steps: int = 0  # primitive steps those escape moves took


def evaluate_oracle_greedy(
    sim: Simulator, episode: Episode, config: GreedyConfig | None = None, cache: DistanceFieldCache | None = None
) -> EpisodeOutcome:
    """Run a whole episode and report success (within the simulator's success distance at the end)."""
    cfg = config if config is not None else GreedyConfig()
    out = EpisodeOutcome(False, math.inf, 0, 0, 0)
    obs = sim.reset(episode)
    oracle = EpisodeOracle(sim.navgrid, episode.goal_view_points, cache)
    for rec in _decisions(sim, obs, oracle, None, cfg):
        out.decisions += 1
        out.escapes += int(rec.escape is not None)
        out.escape_steps += rec.execution.num_steps if rec.escape is not None else 0
        out.primitive_steps = rec.steps_used
        out.collisions += rec.execution.collisions
    d = goal_distance(oracle, sim.pose)
    out.success, out.final_distance = bool(d < sim_success_distance(sim)), d if math.isfinite(d) else math.inf
    return out
