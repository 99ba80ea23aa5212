"""The ``Policy`` protocol: one decision, from what the model sees to the id it chose.

A policy is given a :class:`PolicyInput` (the annotated image, for IIN the goal image, the
rendered prompt, the offered candidates and, for oracle baselines and offline scoring, the
oracle's distance of each) and answers with a :class:`PolicyOutput`: its raw response text
and the chosen candidate id, or ``None`` when the answer names no offered candidate (the
evaluation then executes the authors' default move and counts it as invalid). Policies do
not know the simulator: the evaluation's chooser (:mod:`compassnav.eval.chooser`) turns the
runner's :class:`~compassnav.decision.choice.DecisionView` into an input, so the same
policy answers live episodes and offline Compass-Data samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from compassnav.decision.actions import Candidate
from compassnav.reward.answer import parse_answer


@dataclass(frozen=True)
class Prompt:
    """A system + user prompt pair (the rendered Appendix template, maybe with history)."""

    system: str
    user: str


@dataclass(frozen=True)
class PolicyInput:
    """Everything a policy may look at for one decision."""

    image: np.ndarray  # (H, W, 3) uint8: the annotated view (IIN: view | goal composite)
    prompt: Prompt
    candidates: list[Candidate]  # the offered candidates (ids as drawn)
    distances: list[float | None] | None = None  # oracle metres per offered candidate (None: unknown)
    goal_image: np.ndarray | None = None  # IIN: the goal image alone
    history_images: list[np.ndarray] = field(default_factory=list)  # previous annotated views, oldest first

    @property
    def valid_ids(self) -> list[int]:
        return [c.id for c in self.candidates]


@dataclass(frozen=True)
class PolicyOutput:
    """The raw answer and what it means (``choice`` None: invalid, no offered id)."""

    text: str
    choice: int | None


class Policy(Protocol):
    """Chooses one of the offered candidates."""

    name: str

    def begin_episode(self, episode_id: str) -> None:
        """Called before an episode's first decision (seeded policies reseed here, so an
        episode's answers do not depend on which worker ran which episodes before)."""

    def act(self, inp: PolicyInput) -> PolicyOutput: ...

    def close(self) -> None: ...


def answer_text(choice: int) -> str:
    """The answer block of a baseline that has no reasoning to show."""
    return f"<answer>{int(choice)}</answer>"


def parse_choice(text: str, valid_ids: list[int]) -> int | None:
    """The id a response chose, if it is one of ``valid_ids`` (the reward layer's parser:
    one answer block after any reasoning); None otherwise."""
    choice = parse_answer(text).choice
    return choice if choice is not None and choice in valid_ids else None
