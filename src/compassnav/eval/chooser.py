"""The evaluated agent as a chooser of the one episode runner.

:class:`EvalChooser` hands every decision to the simulator-free
:class:`~compassnav.policy.navigator.Navigator` (cooldown, overlay, prompt, Stop Agent,
stop protocol, default move), with the simulator's ground truth for the oracle policy and
the oracle stop. It adds what only an evaluation needs: the oracle-greedy rule on the live
loop, the counters the evaluation measures read (:class:`~compassnav.eval.measures.EvalTally`)
and the step logs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from compassnav.decision.choice import Choice, DecisionStep, DecisionView
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.greedy import GreedyPolicy
from compassnav.decision.oracle import EpisodeOracle
from compassnav.decision.overlay import draw_candidates
from compassnav.decision.truth import GroundTruth
from compassnav.eval.logs import StepLog
from compassnav.eval.measures import EvalTally
from compassnav.policy.base import Policy
from compassnav.policy.history import History
from compassnav.policy.navigator import Decision, Navigator, greedy_picker
from compassnav.policy.rules import EpisodeRules
from compassnav.policy.stop import StopAgent
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode


def _r(v: float | None, nd: int = 3) -> float | None:
    return None if v is None else round(float(v), nd)


class EvalChooser:
    def __init__(self, sim: Simulator, episode: Episode, oracle: EpisodeOracle, policy: Policy, stop: StopAgent,
                 rules: EpisodeRules, history: History, tally: EvalTally, log: StepLog,
                 goal_rgb: np.ndarray | None = None, greedy: GreedyPolicy | None = None,
                 apm: ActionProposalConfig | None = None, habitat_radius: float | None = None) -> None:
        self.sim, self.episode, self.oracle = sim, episode, oracle
        # eval.scoring=habitat: the ground truth (the oracle Stop Agent's, the logs') is the
        # scoring's: geodesic only, habitat-lab's radius, so the oracle stops where it scores
        self.habitat_radius = habitat_radius
        self.tally, self.log = tally, log
        self.greedy = greedy  # the oracle policy on the live loop: the oracle-greedy rule of decision.greedy
        self.navigator = Navigator(policy, stop, rules, history, sim.camera, episode.task, episode.goal_category,
                                   apm, goal_rgb, offer_turn_around_always=greedy is not None)
        self.pending: dict[str, Any] = {}
        policy.begin_episode(episode.episode_id)

    def close(self) -> None:
        self.navigator.close()

    # -- one decision ---------------------------------------------------------------------
    def choose(self, view: DecisionView) -> Choice | None:
        pick = greedy_picker(self.greedy, view) if self.greedy is not None else None
        if self.habitat_radius is None:
            truth = GroundTruth.of(view, self.oracle, self.sim.success_distance)
        else:
            truth = GroundTruth.of(view, self.oracle, self.habitat_radius, geodesic_only=True)
        d = self.navigator.decide(view.observation.rgb, view.pose, view.candidates, truth, pick)
        t = self.tally
        t.stop_calls += 1
        t.stop_yes += int(d.stop_answer.stop)
        t.stop_unparsed += int(not d.stop_answer.parsed)
        t.default_arrow_steps += int(d.default_arrows)
        t.invalid += int(d.invalid)
        self._log_step(view, d, truth.goal_distance)
        return d.choice

    def observed(self, step: DecisionStep) -> None:
        t, choice = self.tally, step.choice
        if self.greedy is not None:
            self.greedy.observed(step)
        t.decisions += 1
        t.primitive_steps = step.steps_used
        self.navigator.observed(step.view.step, choice)
        self.pending.update(primitives=step.execution.num_steps, collisions=step.execution.collisions,
                            steps_used=step.steps_used)
        self.log.record(self.pending)
        self.pending = {}

    def _log_step(self, view: DecisionView, d: Decision, goal_distance: float) -> None:
        nav, out, ans, choice = d.nav, d.output, d.stop_answer, d.choice
        k = view.step
        chosen = choice.candidate_id
        if self.log.cfg.video:  # the video shows the chosen arrow in green
            shown = draw_candidates(view.observation.rgb, nav.candidates, self.sim.camera,
                                    chosen if chosen >= 0 else None)
            self.log.video_frame(self.navigator.composite(shown))
        rec = {
            "step": k,
            "pose": [round(v, 4) for v in view.pose.to_list()],
            "goal_distance": _r(goal_distance),
            "candidates": [{"id": c.id, "r": _r(c.r), "theta": _r(c.theta), "distance": _r(dist)}
                           for c, dist in zip(nav.candidates, nav.distances or [], strict=True)],
            "optimal_id": view.optimal_id,
            "default_arrows": d.default_arrows,
            "system_prompt": nav.prompt.system,
            "prompt": nav.prompt.user,
            "response": None if out is None else out.text,
            "chosen_id": chosen,
            "invalid": d.invalid,
            "action": {"r": _r(choice.action.r), "theta": _r(choice.action.theta)},
            "stop_response": ans.text,
            "stop": ans.stop,
            "stop_parsed": ans.parsed,
            "frame_raw": self.log.frame(k, "raw", view.observation.rgb),
            "frame_annotated": self.log.frame(k, "annotated", nav.image),
            "frame_explored": (self.log.frame(k, "explored", view.explored.to_image(view.pose))
                               if self.log.cfg.explored_map else None),
        }
        if choice.stop:
            self.log.record(rec)
        else:
            self.pending = rec

