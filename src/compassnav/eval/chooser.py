"""The evaluated agent as a chooser of the one episode runner.

At every decision :class:`EvalChooser` draws the offered candidates on the frame (the
turn-around cooldown applied), renders the paper's prompt (plus the history variant),
asks the Stop Agent on the raw frame and the policy on the annotated one (in parallel for
model Stop Agents), applies the stop protocol (:mod:`compassnav.eval.rules`) and returns
the candidate, the default move (invalid answer) or STOP. It counts what the evaluation
measures read (:class:`~compassnav.eval.measures.EvalTally`) and logs each step.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from compassnav.data.prompts import render_prompt
from compassnav.decision.actions import TURN_AROUND_ID, Candidate, PolarAction
from compassnav.decision.choice import (
    DEFAULT_MOVE_ID,
    ESCAPE_ID,
    Choice,
    DecisionStep,
    DecisionView,
)
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.greedy import GreedyPolicy
from compassnav.decision.oracle import EpisodeOracle, optimal_id
from compassnav.decision.overlay import compose_iin, draw_candidates
from compassnav.eval.logs import StepLog
from compassnav.eval.measures import EvalTally
from compassnav.eval.rules import EpisodeRules, default_arrows, offered, single_call
from compassnav.policy.base import Policy, PolicyInput, PolicyOutput, Prompt, answer_text
from compassnav.policy.history import History, PastStep
from compassnav.policy.stop import NeverStop, OracleStop, StopAgent, StopAnswer, StopInput
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode

STOP_TASK = {"objectnav": "stop_objectnav", "iin": "stop_iin"}


def _r(v: float | None, nd: int = 3) -> float | None:
    return None if v is None else round(float(v), nd)


class EvalChooser:
    def __init__(self, sim: Simulator, episode: Episode, oracle: EpisodeOracle, policy: Policy, stop: StopAgent,
                 rules: EpisodeRules, history: History, tally: EvalTally, log: StepLog,
                 goal_rgb: np.ndarray | None = None, greedy: GreedyPolicy | None = None,
                 apm: ActionProposalConfig | None = None) -> None:
        self.sim, self.episode, self.oracle = sim, episode, oracle
        self.policy, self.stop, self.rules, self.history = policy, stop, rules, history
        self.tally, self.log, self.goal_rgb = tally, log, goal_rgb
        self.greedy = greedy  # the oracle policy on the live loop: the oracle-greedy rule of decision.greedy
        self.apm = apm if apm is not None else ActionProposalConfig()  # the default arrows' settings
        self.since_turn_around = rules.turn_around_cooldown  # action 0 is offered at the start
        self.last_stop_yes = False
        self.pending: dict[str, Any] = {}
        self._frame: np.ndarray | None = None
        model_stop = not isinstance(stop, (OracleStop, NeverStop))
        self._pool = ThreadPoolExecutor(1) if (model_stop and rules.concurrent_stop) else None
        self.single_call = single_call(rules.stop_protocol, model_stop)
        s = render_prompt(STOP_TASK[episode.task], episode.goal_category)
        self.stop_prompt = Prompt(s.system, s.user)
        policy.begin_episode(episode.episode_id)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    # -- inputs ---------------------------------------------------------------------------
    def _composite(self, rgb: np.ndarray) -> np.ndarray:
        return compose_iin(rgb, self.goal_rgb) if self.goal_rgb is not None else rgb

    def _nav_input(self, view: DecisionView, cands: list[Candidate], dists: list[float | None]) -> PolicyInput:
        img = draw_candidates(view.observation.rgb, cands, self.sim.camera)
        arrows = sum(1 for c in cands if c.id != TURN_AROUND_ID)
        p = render_prompt(self.episode.task, self.episode.goal_category, arrows + 1)
        prompt, frames = self.history.apply(Prompt(p.system, p.user))
        self._frame = img
        return PolicyInput(self._composite(img), prompt, cands, dists, self.goal_rgb, frames)

    def _stop_input(self, view: DecisionView) -> StopInput:
        obs = view.observation
        return StopInput(self._composite(obs.rgb), self.stop_prompt, self.goal_rgb,
                         self.oracle.goal_distance(view.pose), self.sim.success_distance, obs.instance,
                         tuple(self.episode.goal_object_ids))

    # -- one decision ---------------------------------------------------------------------
    def choose(self, view: DecisionView) -> Choice | None:
        dist_of = dict(zip((c.id for c in view.candidates), view.distances, strict=True))
        cooldown = 0 if self.greedy is not None else self.rules.turn_around_cooldown  # greedy: needs ids 0..n
        cands = offered(view.candidates, self.since_turn_around, cooldown)
        nav = self._nav_input(view, cands, [dist_of[c.id] for c in cands])
        stop_in = self._stop_input(view)
        out: PolicyOutput | None = None
        if self._pool is not None and self.greedy is None:
            future = self._pool.submit(self.stop.ask, stop_in)
            out = self.policy.act(nav)
            ans = future.result()
        else:
            ans = self.stop.ask(stop_in)
        self._count_stop(ans)
        default_step = False
        if ans.stop:
            if self.single_call or self.last_stop_yes:
                self.last_stop_yes = True
                self._log_step(view, nav, None, ans, Choice.stop_here(ans.text), default_step)
                return Choice.stop_here(ans.text)
            cands = default_arrows(view.pose, self.sim.camera.intrinsics.hfov, self.apm)
            nav = self._nav_input(view, cands, self.oracle.annotate(cands, view.pose))
            out, default_step = None, True
            self.tally.default_arrow_steps += 1
        self.last_stop_yes = ans.stop
        if self.greedy is not None:
            choice = self._greedy_choice(view, nav)
            self._log_step(view, nav, PolicyOutput(choice.response or "", choice.candidate_id), ans, choice, default_step)
            return choice
        if out is None:
            out = self.policy.act(nav)
        if out.choice is None:
            self.tally.invalid += 1
            choice = Choice(DEFAULT_MOVE_ID, PolarAction(self.rules.default_move_m, 0.0), response=out.text)
        else:
            chosen = next(c for c in nav.candidates if c.id == out.choice)
            choice = Choice(chosen.id, chosen.action, response=out.text)
        self._log_step(view, nav, out, ans, choice, default_step)
        return choice

    def _greedy_choice(self, view: DecisionView, nav: PolicyInput) -> Choice:
        """The oracle-greedy rule on the offered candidates (an escape move when it is stuck)."""
        dists = list(nav.distances or [])
        here = replace(view, candidates=nav.candidates, distances=dists, optimal_id=optimal_id(nav.candidates, dists))
        c = self.greedy.choose(here)  # type: ignore[union-attr]
        text = "<answer>escape</answer>" if c.candidate_id == ESCAPE_ID else answer_text(c.candidate_id)
        return Choice(c.candidate_id, c.action, reached=c.reached, response=text)

    def _count_stop(self, ans: StopAnswer) -> None:
        self.tally.stop_calls += 1
        self.tally.stop_yes += int(ans.stop)
        self.tally.stop_unparsed += int(not ans.parsed)

    def observed(self, step: DecisionStep) -> None:
        t, choice = self.tally, step.choice
        if self.greedy is not None:
            self.greedy.observed(step)
        t.decisions += 1
        t.primitive_steps = step.steps_used
        turned = choice.candidate_id == TURN_AROUND_ID
        self.since_turn_around = 0 if turned else self.since_turn_around + 1
        label = "default move" if choice.candidate_id == DEFAULT_MOVE_ID else str(choice.candidate_id)
        self.history.add(PastStep(step.view.step, label, choice.action.r, choice.action.theta, self._frame))
        self.pending.update(primitives=step.execution.num_steps, collisions=step.execution.collisions,
                            steps_used=step.steps_used)
        self.log.record(self.pending)
        self.pending = {}

    def _log_step(self, view: DecisionView, nav: PolicyInput, out: PolicyOutput | None, ans: StopAnswer,
                  choice: Choice, default_step: bool) -> None:
        k = view.step
        chosen = choice.candidate_id
        if self.log.cfg.video:  # the video shows the chosen arrow in green
            shown = draw_candidates(view.observation.rgb, nav.candidates, self.sim.camera,
                                    chosen if chosen >= 0 else None)
            self.log.video_frame(self._composite(shown))
        rec = {
            "step": k,
            "pose": [round(v, 4) for v in view.pose.to_list()],
            "goal_distance": _r(self.oracle.goal_distance(view.pose)),
            "candidates": [{"id": c.id, "r": _r(c.r), "theta": _r(c.theta), "distance": _r(d)}
                           for c, d in zip(nav.candidates, nav.distances or [], strict=True)],
            "optimal_id": view.optimal_id,
            "default_arrows": default_step,
            "system_prompt": nav.prompt.system,
            "prompt": nav.prompt.user,
            "response": None if out is None else out.text,
            "chosen_id": chosen,
            "invalid": out is not None and out.choice is None,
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
