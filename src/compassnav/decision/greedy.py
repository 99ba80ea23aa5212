"""The oracle-greedy policy: at every decision take the candidate nearest to the goal.

This module is the one place the oracle's step choice lives (:class:`GreedyPolicy`:
given the candidates, their annotated distances, where each really ends and the visit
history, which candidate or escape move to execute). It is a
:class:`~compassnav.decision.choice.Chooser` of the episode runner
(:mod:`compassnav.rollout`): ``compassnav decide``, the reliability tests and the GenData
agent (``compassnav.data.gendata``) all run it there.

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
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from compassnav.decision.actions import TURN_AROUND_ID, PolarAction
from compassnav.decision.choice import ESCAPE_ID, Choice, DecisionStep, DecisionView
from compassnav.decision.config import GreedyPolicyConfig
from compassnav.decision.controller import dry_run
from compassnav.decision.oracle import optimal_id
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.types import Pose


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
        return [dry_run(self.kin, pose, a) for a in actions]

    def _dist(self, ends: list[Pose]) -> list[float | None]:
        if not ends:
            return []
        d = self.distance(np.array([[e.x, e.y] for e in ends], dtype=np.float64))
        return [float(v) if math.isfinite(v) else None for v in d]

    def choose(self, view: DecisionView) -> Choice:
        """The candidate with the lowest score (reached goal distance + penalties; ties:
        lower id; none reachable: turn around). The only way to look sideways is to move,
        so a second turn-around in a row is replaced by the best moving candidate; and when
        that still brings no progress after ``escape_after`` decisions that brought none,
        the escape move replaces it (``chosen_id = ESCAPE_ID``)."""
        cfg, st = self.cfg, self.state
        pose, cands, distances = view.pose, view.candidates, view.distances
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
            return Choice(ESCAPE_ID, escape, reached=reached)
        return Choice(chosen, cands[chosen].action, reached=reached)

    def observed(self, step: DecisionStep) -> None:
        """Update the no-progress counter with where the executed action left the agent."""
        self.moved_to(step.execution.final_pose)

    def moved_to(self, pose: Pose) -> None:
        st = self.state
        gained = float(self.distance(np.array([[pose.x, pose.y]]))[0]) < st.here - self.cfg.min_progress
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
