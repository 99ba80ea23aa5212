"""What a chooser sees at a decision point and what it answers.

One decision of the paper's loop: the agent looks (:class:`DecisionView`: the frame, the
APM's numbered candidates and the oracle's distance for each) and a chooser answers with a
:class:`Choice` (a candidate to execute, an escape move, or STOP). The oracle-greedy policy,
the GenData recorder, the distillation teacher and, later, evaluated models are all
:class:`Chooser`s of the one episode runner (:mod:`compassnav.rollout`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from compassnav.decision.actions import Candidate, PolarAction
from compassnav.decision.controller import Execution
from compassnav.decision.explore_map import ExploredMap
from compassnav.sim.types import Episode, Observation, Pose

ESCAPE_ID = -1
"""``Choice.candidate_id`` of a move that is none of the offered candidates (an escape)."""

STOP_ID = -2
"""``Choice.candidate_id`` of STOP: the episode ends where the agent stands."""

DEFAULT_MOVE_ID = -3
"""``Choice.candidate_id`` of the authors' default move, executed when a model's answer names
no offered candidate (their navigation loop: a 0.2 m forward move, counted as invalid)."""

CHOICE_NAMES = {ESCAPE_ID: "escape (none of the arrows)", STOP_ID: "STOP",
                DEFAULT_MOVE_ID: "default move (invalid answer)"}
"""What a chosen id that is no offered arrow means, for people (logs, the report, the relay)."""


def choice_name(candidate_id: int) -> str:
    """``candidate 2``, or what a special id means (``STOP``, ``escape ...``)."""
    return CHOICE_NAMES.get(candidate_id, f"candidate {candidate_id}")


@dataclass
class DecisionView:
    """Everything known at one decision point, before choosing."""

    episode: Episode
    step: int  # decision index within the episode (branches continue their parent's count)
    pose: Pose
    observation: Observation
    explored: ExploredMap  # already updated with ``observation``
    candidates: list[Candidate]
    distances: list[float | None]  # oracle: geodesic metres from each landing point (None: unreachable)
    optimal_id: int | None  # argmin of ``distances`` (None: nothing reachable)
    steps_used: int  # primitive steps spent before this decision


@dataclass(frozen=True)
class Choice:
    """A chooser's answer: execute ``action`` (candidate ``candidate_id``), or stop."""

    candidate_id: int  # an offered id, ESCAPE_ID or STOP_ID
    action: PolarAction
    reached: list[float | None] | None = None  # the oracle policy's goal distance where each candidate really ends
    response: str | None = None  # a model's raw answer text

    @property
    def escape(self) -> bool:
        return self.candidate_id == ESCAPE_ID

    @property
    def stop(self) -> bool:
        return self.candidate_id == STOP_ID

    @classmethod
    def of(cls, view: DecisionView, candidate_id: int, **extra: object) -> Choice:
        """The offered candidate ``candidate_id`` of ``view``."""
        return cls(candidate_id, view.candidates[candidate_id].action, **extra)  # type: ignore[arg-type]

    @classmethod
    def stop_here(cls, response: str | None = None) -> Choice:
        return cls(STOP_ID, PolarAction(0.0, 0.0), response=response)


@dataclass
class DecisionStep:
    """One executed decision: the view, the choice and what the controller did."""

    view: DecisionView
    choice: Choice
    execution: Execution
    steps_used: int  # primitive steps spent after this decision

    @property
    def pose(self) -> Pose:
        return self.view.pose


class Chooser(Protocol):
    """Picks the action at each decision point of an episode."""

    def choose(self, view: DecisionView) -> Choice | None:
        """The action to take; ``None`` gives the episode up (e.g. a teacher that failed)."""

    def observed(self, step: DecisionStep) -> None:
        """Called after the choice was executed (the pose it left the agent in is
        ``step.execution.final_pose``)."""
