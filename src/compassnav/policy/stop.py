"""The Stop Agent (paper §4, Appendix stop prompts): is the agent at its goal?

Asked at every decision on the raw RGB (IIN: the view | goal-image composite, as its
prompt describes) with the Appendix stop prompt; answer 1 = stop, 0 = continue. Which
protocol turns answers into STOP (the authors' two calls, or one) is the evaluation's
rule (:mod:`compassnav.eval.chooser`). Implementations:

* :class:`ModelStop`: a model behind a :class:`~compassnav.policy.model.Generator`; an
  unparsable answer (or none at all) counts as "continue" and is flagged for the log
  (the authors' parser crashes there);
* :class:`OracleStop`: stop when within the success distance
  (:func:`~compassnav.rollout.measures.within_success_distance`) *and* a goal instance is
  visible in the instance mask (at least ``min_goal_pixels`` pixels) - for ablations; the
  rule is :func:`compassnav.rollout.stop_rule.oracle_stops`, which also labels GenData's
  stop samples (the Stop Agent's training data);
* :class:`NeverStop`: always continue (the episode ends by the budget).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from compassnav.policy.base import Prompt, parse_choice
from compassnav.policy.model import Generator
from compassnav.prompts.answers import CONTINUE_ANSWER, STOP_ANSWER
from compassnav.rollout.stop_rule import MIN_GOAL_PIXELS, goal_visible, oracle_stops

STOP_IDS = [CONTINUE_ANSWER, STOP_ANSWER]
__all__ = ["CONTINUE_ANSWER", "MIN_GOAL_PIXELS", "STOP_ANSWER", "STOP_IDS", "ModelStop", "NeverStop", "OracleStop",
           "StopAgent", "StopAnswer", "StopInput"]


@dataclass(frozen=True)
class StopInput:
    image: np.ndarray  # raw RGB (IIN: raw view | goal composite)
    prompt: Prompt
    goal_image: np.ndarray | None = None
    goal_distance: float = float("inf")  # oracle: min(geodesic, Euclidean) to the nearest view point
    success_distance: float | None = None  # oracle: the simulator's (SimConfig.success_distance), never a copy
    instance: np.ndarray | None = None  # oracle: per-pixel object ids
    goal_object_ids: tuple[int, ...] = ()


@dataclass(frozen=True)
class StopAnswer:
    text: str
    stop: bool
    parsed: bool = True  # False: unparsable, counted as continue


class StopAgent(Protocol):
    name: str
    is_model: bool  # a model's answers may be wrong (the two-call protocol guards them); the oracle's are not

    def ask(self, inp: StopInput) -> StopAnswer: ...

    def close(self) -> None: ...


class NeverStop:
    name = "never"
    is_model = False

    def ask(self, inp: StopInput) -> StopAnswer:
        return StopAnswer("", False)

    def close(self) -> None:
        pass


class OracleStop:
    name = "oracle"
    is_model = False

    def __init__(self, min_goal_pixels: int = MIN_GOAL_PIXELS) -> None:
        self.min_goal_pixels = int(min_goal_pixels)

    def visible(self, inp: StopInput) -> bool:
        return goal_visible(inp.instance, inp.goal_object_ids, self.min_goal_pixels)

    def ask(self, inp: StopInput) -> StopAnswer:
        if inp.success_distance is None:
            raise ValueError("the oracle stop needs the simulator's success distance")
        stop = oracle_stops(inp.goal_distance, inp.success_distance, lambda: inp.instance, inp.goal_object_ids,
                            self.min_goal_pixels)
        return StopAnswer(f"<answer>{STOP_ANSWER if stop else CONTINUE_ANSWER}</answer>", stop)

    def close(self) -> None:
        pass


class ModelStop:
    is_model = True

    def __init__(self, generator: Generator) -> None:
        self.generator = generator
        self.name = generator.name

    def ask(self, inp: StopInput) -> StopAnswer:
        text = self.generator.generate(inp.prompt, [inp.image], STOP_IDS)
        choice = parse_choice(text, STOP_IDS) if text is not None else None
        if choice is None:
            return StopAnswer(text or "", False, parsed=False)
        return StopAnswer(text, choice == STOP_ANSWER)

    def close(self) -> None:
        self.generator.close()
