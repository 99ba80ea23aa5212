"""What the navigation model is given at one decision: the candidates drawn on the view
(for IIN beside the goal image) and the paper's prompt for that many actions; and what
the Stop Agent is asked at the same decision (:func:`stop_model_input`: the raw view,
IIN beside the goal image, with the Appendix stop prompt).

The one builder of the model input. GenData and distillation record it as a sample
(:meth:`compassnav.data.gendata.GenDataAgent.sample`), the :class:`~compassnav.policy.navigator.Navigator`
shows it to a policy in evaluation and serving: a model is evaluated on exactly the input
it was trained on. The same holds for the Stop Agent's question: GenData records it as a
stop sample (:mod:`compassnav.data.stop_samples`), the Navigator asks it. The Navigator may add its history variant on top (paper Table 7;
``none``, the default, adds nothing), which datasets never carry.

It lives in ``decision/`` beside the overlay it draws with: the prompts it renders are
the leaf package :mod:`compassnav.prompts`, so both ``data/`` and ``policy/`` reach it
without importing each other, and ``prompts/`` stays free of images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compassnav.decision.actions import TURN_AROUND_ID, Candidate
from compassnav.decision.overlay import compose_iin, draw_candidates
from compassnav.prompts.templates import Prompt, render_prompt
from compassnav.sim.types import Camera

STOP_TASK = {"objectnav": "stop_objectnav", "iin": "stop_iin"}
"""The Stop Agent's prompt for each navigation task (Appendix, stop prompts)."""


@dataclass(frozen=True)
class ModelInput:
    """One decision as the model sees it."""

    image: np.ndarray  # (H, W, 3) uint8: the annotated view; IIN: view | goal composite
    view: np.ndarray  # the annotated view alone (what a history of frames keeps)
    prompt: Prompt  # the rendered Appendix template and its version


def num_actions(candidates: list[Candidate]) -> int:
    """The action count the prompt names: the arrows plus action 0 (turn around), whether
    or not the turn-around is offered at this step (its cooldown may hide it)."""
    return sum(1 for c in candidates if c.id != TURN_AROUND_ID) + 1


def model_input(rgb: np.ndarray, candidates: list[Candidate], camera: Camera, task: str, goal: str,
                goal_rgb: np.ndarray | None = None) -> ModelInput:
    """The model input for ``candidates`` on the raw frame ``rgb`` (``goal_rgb``: IIN)."""
    view = draw_candidates(rgb, candidates, camera)
    image = compose_iin(view, goal_rgb) if goal_rgb is not None else view
    return ModelInput(image, view, render_prompt(task, goal, num_actions(candidates)))


def stop_model_input(rgb: np.ndarray, task: str, goal: str, goal_rgb: np.ndarray | None = None) -> ModelInput:
    """The Stop Agent's question on the raw (un-annotated) frame ``rgb``: the view (IIN:
    the view | goal-image composite its prompt describes) and the Appendix stop prompt."""
    if task not in STOP_TASK:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(STOP_TASK)}")
    image = compose_iin(rgb, goal_rgb) if goal_rgb is not None else rgb
    return ModelInput(image, rgb, render_prompt(STOP_TASK[task], goal))
