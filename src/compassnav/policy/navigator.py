"""The navigating agent around a policy, without a simulator: one definition of the
authors' decision rules, used by evaluation and by the navigation server alike.

At each decision :class:`Navigator` is given the raw frame, the pose and the APM's
candidates, and

1. offers them with the turn-around cooldown applied (:func:`~compassnav.policy.rules.offered`);
2. draws them on the frame (IIN: beside the goal image) and renders the paper's prompt
   with the builder GenData records its samples with
   (:func:`~compassnav.decision.model_input.model_input`), plus the history variant;
3. asks the Stop Agent on the raw frame and the policy on the annotated one (in parallel
   for a model Stop Agent, as the authors);
4. applies the stop protocol: STOP, or the default arrows after a first "stop" of the
   two-call protocol;
5. turns the answer into a :class:`~compassnav.decision.choice.Choice`: the chosen
   candidate, or the authors' default move when the answer names no offered id.

What only a simulator knows (the oracle's distances, the instance mask for the oracle
stop) comes in an optional :class:`GroundTruth`; a robot has none, and then neither the
oracle policy nor the oracle stop can be used. Evaluation
(:class:`~compassnav.eval.chooser.EvalChooser`) adds its logs and the oracle-greedy rule;
the server (:mod:`compassnav.serve.session`) adds perception from a robot's frames.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from compassnav.decision.actions import TURN_AROUND_ID, Candidate, PolarAction
from compassnav.decision.choice import DEFAULT_MOVE_ID, Choice, DecisionView
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.greedy import GreedyPolicy
from compassnav.decision.model_input import STOP_TASK, model_input, stop_model_input
from compassnav.decision.oracle import optimal_id
from compassnav.decision.overlay import compose_iin
from compassnav.decision.truth import GroundTruth
from compassnav.policy.base import Policy, PolicyInput, PolicyOutput, Prompt, answer_text
from compassnav.policy.history import History, PastStep
from compassnav.policy.rules import EpisodeRules, default_arrows, offered, single_call
from compassnav.policy.stop import StopAgent, StopAnswer, StopInput
from compassnav.sim.types import Camera, Pose


@dataclass(frozen=True)
class Decision:
    """One decision: what the policy was shown, what it and the Stop Agent answered, and
    the resulting choice (``output`` None: the policy was not asked)."""

    choice: Choice
    nav: PolicyInput
    output: PolicyOutput | None
    stop_answer: StopAnswer
    default_arrows: bool  # a first "stop" replaced the candidates with the default arrows

    @property
    def invalid(self) -> bool:
        return self.output is not None and self.output.choice is None


Picker = Callable[[PolicyInput], Choice]
"""Replaces the policy's answer (the oracle-greedy rule, which needs the whole view)."""


def greedy_picker(greedy: GreedyPolicy, view: DecisionView) -> Picker:
    """The oracle policy on a live loop: the oracle-greedy rule of GenData
    (:mod:`compassnav.decision.greedy`) on the candidates offered at ``view``, an escape
    move when it is stuck."""

    def pick(nav: PolicyInput) -> Choice:
        dists = list(nav.distances or [])
        here = replace(view, candidates=nav.candidates, distances=dists, optimal_id=optimal_id(nav.candidates, dists))
        c = greedy.choose(here)
        text = "<answer>escape</answer>" if c.escape else answer_text(c.candidate_id)
        return Choice(c.candidate_id, c.action, reached=c.reached, response=text)

    return pick


class DecisionCancelled(RuntimeError):
    """The caller gave up on the decision (a server step past its timeout)."""


def _check(cancelled: threading.Event | None) -> None:
    if cancelled is not None and cancelled.is_set():
        raise DecisionCancelled("the decision was cancelled")


class Navigator:
    """The agent of one episode: a policy and a Stop Agent under the authors' rules.

    ``offer_turn_around_always`` switches the cooldown off (the oracle-greedy rule expects
    candidates 0..n). Call :meth:`observed` once the choice was executed, and :meth:`close`
    at the end of the episode (it stops the Stop Agent's thread, not the models)."""

    def __init__(self, policy: Policy, stop: StopAgent, rules: EpisodeRules, history: History, camera: Camera,
                 task: str, goal_category: str, apm: ActionProposalConfig | None = None,
                 goal_rgb: np.ndarray | None = None, offer_turn_around_always: bool = False) -> None:
        if task not in STOP_TASK:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(STOP_TASK)}")
        if task == "iin" and goal_rgb is None:
            raise ValueError("an IIN episode needs its goal image")
        self.policy, self.stop, self.rules, self.history = policy, stop, rules, history
        self.camera, self.task, self.goal_category, self.goal_rgb = camera, task, goal_category, goal_rgb
        self.apm = apm if apm is not None else ActionProposalConfig()  # the default arrows' settings
        self.cooldown = 0 if offer_turn_around_always else rules.turn_around_cooldown
        self.since_turn_around = rules.turn_around_cooldown  # action 0 is offered at the start
        self.last_stop_yes = False
        self.frame: np.ndarray | None = None  # the last annotated view (without the goal image)
        self.model_stop = stop.is_model
        self._pool = ThreadPoolExecutor(1) if (self.model_stop and rules.concurrent_stop) else None
        self.single_call = single_call(rules.stop_protocol, self.model_stop)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # -- inputs ---------------------------------------------------------------------------
    def composite(self, rgb: np.ndarray) -> np.ndarray:
        """What a model sees for ``rgb``: the frame, or for IIN the frame | goal composite."""
        return compose_iin(rgb, self.goal_rgb) if self.goal_rgb is not None else rgb

    def _nav_input(self, rgb: np.ndarray, cands: list[Candidate], dists: list[float | None] | None) -> PolicyInput:
        """The model input GenData records for this state (one builder), plus the history variant."""
        shown = model_input(rgb, cands, self.camera, self.task, self.goal_category, self.goal_rgb)
        prompt, frames = self.history.apply(Prompt(shown.prompt.system, shown.prompt.user))
        self.frame = shown.view
        return PolicyInput(shown.image, prompt, cands, dists, self.goal_rgb, frames)

    def _stop_input(self, rgb: np.ndarray, truth: GroundTruth | None) -> StopInput:
        """The Stop Agent's question GenData records for this state (one builder)."""
        asked = stop_model_input(rgb, self.task, self.goal_category, self.goal_rgb)
        prompt = Prompt(asked.prompt.system, asked.prompt.user)
        if truth is None:
            return StopInput(asked.image, prompt, self.goal_rgb)
        return StopInput(asked.image, prompt, self.goal_rgb, truth.goal_distance,
                         truth.success_distance, truth.instance, truth.goal_object_ids)

    # -- one decision ---------------------------------------------------------------------
    def decide(self, rgb: np.ndarray, pose: Pose, candidates: list[Candidate], truth: GroundTruth | None = None,
               pick: Picker | None = None, cancelled: threading.Event | None = None) -> Decision:
        """The choice at ``pose`` among the APM's ``candidates`` (ids as proposed). A set
        ``cancelled`` (the server gave up on this step: its 504 went out) ends the decision
        with :class:`DecisionCancelled` before the next model call instead of making it."""
        _check(cancelled)
        dist_of = dict(zip((c.id for c in candidates), truth.distances, strict=True)) if truth else None
        cands = offered(candidates, self.since_turn_around, self.cooldown)
        nav = self._nav_input(rgb, cands, [dist_of[c.id] for c in cands] if dist_of is not None else None)
        stop_in = self._stop_input(rgb, truth)
        out: PolicyOutput | None = None
        if self._pool is not None and pick is None:
            future = self._pool.submit(self.stop.ask, stop_in)
            out = self.policy.act(nav)
            ans = future.result()
        else:
            ans = self.stop.ask(stop_in)
        default_step = False
        if ans.stop:
            if self.single_call or self.last_stop_yes:
                self.last_stop_yes = True
                return Decision(Choice.stop_here(ans.text), nav, None, ans, False)
            arrows = default_arrows(pose, self.camera.intrinsics.hfov, self.apm)
            nav = self._nav_input(rgb, arrows, truth.annotate(arrows, pose) if truth is not None else None)
            out, default_step = None, True
        self.last_stop_yes = ans.stop
        if pick is not None:
            choice = pick(nav)
            return Decision(choice, nav, PolicyOutput(choice.response or "", choice.candidate_id), ans, default_step)
        if out is None:
            _check(cancelled)  # e.g. the Stop Agent's first "1" came back after the step's 504
            out = self.policy.act(nav)
        if out.choice is None:
            choice = Choice(DEFAULT_MOVE_ID, PolarAction(self.rules.default_move_m, 0.0), response=out.text)
        else:
            chosen = next(c for c in nav.candidates if c.id == out.choice)
            choice = Choice(chosen.id, chosen.action, response=out.text)
        return Decision(choice, nav, out, ans, default_step)

    def observed(self, step: int, choice: Choice) -> None:
        """``choice`` (of decision ``step``) was executed: the cooldown and history advance."""
        self.since_turn_around = 0 if choice.candidate_id == TURN_AROUND_ID else self.since_turn_around + 1
        label = "default move" if choice.candidate_id == DEFAULT_MOVE_ID else str(choice.candidate_id)
        self.history.add(PastStep(step, label, choice.action.r, choice.action.theta, self.frame))
