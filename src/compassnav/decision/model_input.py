"""What the navigation model is given at one decision: the candidates drawn on the view
(for IIN beside the goal image) and the paper's prompt for that many actions.

The one builder of the model input. GenData and distillation record it as a sample
(:meth:`compassnav.data.gendata.GenDataAgent.sample`), the :class:`~compassnav.policy.navigator.Navigator`
shows it to a policy in evaluation and serving: a model is evaluated on exactly the input
it was trained on. The Navigator may add its history variant on top (paper Table 7;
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
