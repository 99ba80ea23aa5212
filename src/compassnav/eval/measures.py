"""Evaluation measures, in the shape of :mod:`compassnav.rollout.measures` (which defines
distance to goal, success, path length, SPL and soft SPL once; these extend that set).

* ``decisions``: decisions executed (model calls that moved the agent; STOP is none);
* ``primitive_steps``: primitive steps spent (ceil(r/0.25) + ceil(|theta|/30 deg) per
  commanded action, as the runner charges them);
* ``invalid_rate``: fraction of decisions whose answer named no offered id (executed as
  the default move);
* ``stop_calls``: times the Stop Agent was asked;
* ``success`` in the ``lenient`` variant (:class:`LenientSuccess`): the authors' code also
  scores an episode that ended by the budget or the decision cap, if it ended within the
  success distance; the paper and habitat require STOP (:class:`~compassnav.rollout.Success`).

The counting measures read an :class:`EvalTally` that the evaluation's chooser fills in
(the runner's :class:`~compassnav.rollout.measures.EpisodeState` carries poses only).
The outcome label is a function of the finished rollout: :func:`outcome_label`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from compassnav.rollout.measures import (
    SPL,
    DistanceToGoal,
    EpisodeState,
    Measure,
    Measures,
    PathLength,
    SoftSPL,
    Success,
    within_success_distance,
)
from compassnav.rollout.runner import Outcome, Rollout

LENIENT_ENDINGS = (Outcome.STOPPED, Outcome.BUDGET, Outcome.DECISION_CAP)
"""Endings the authors' code scores by the final distance (not GAVE_UP: nothing ran)."""

OUTCOME_LABELS = ("success", "false_positive_stop", "budget_exhausted", "decision_cap", "gave_up")


@dataclass
class EvalTally:
    """What the chooser counts during one episode."""

    decisions: int = 0
    primitive_steps: int = 0
    invalid: int = 0
    stop_calls: int = 0
    stop_yes: int = 0
    stop_unparsed: int = 0
    default_arrow_steps: int = 0  # decisions taken on the default arrows (first stop "yes")


class _TallyMeasure(Measure):
    def __init__(self, tally: EvalTally) -> None:
        self.tally = tally

    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.update(state, done)


class Decisions(_TallyMeasure):
    name = "decisions"

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = float(self.tally.decisions)


class PrimitiveSteps(_TallyMeasure):
    name = "primitive_steps"

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = float(self.tally.primitive_steps)


class InvalidRate(_TallyMeasure):
    name = "invalid_rate"

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        t = self.tally
        self.value = t.invalid / t.decisions if t.decisions else 0.0


class StopCalls(_TallyMeasure):
    name = "stop_calls"

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = float(self.tally.stop_calls)


class LenientSuccess(Success):
    """``success`` as the authors' code scores it: within the success distance at the end of
    any episode that ran (STOP, budget or decision cap). Bind the rollout with :meth:`bind`."""

    def __init__(self) -> None:
        self.rollout: Rollout | None = None

    def bind(self, rollout: Rollout) -> None:
        self.rollout = rollout

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        ended = self.rollout is not None and self.rollout.outcome in LENIENT_ENDINGS
        within = within_success_distance(done["distance_to_goal"].value, state.success_distance)
        self.value = float((state.stopped or ended) and within)


def eval_measures(tally: EvalTally, lenient: bool = False) -> tuple[Measures, LenientSuccess | None]:
    """The rollout's measures plus the evaluation's; with ``lenient`` the success measure is
    :class:`LenientSuccess` (returned too, to be bound to the rollout)."""
    success = LenientSuccess() if lenient else Success()
    items = [DistanceToGoal(), success, PathLength(), SPL(), SoftSPL(),
             Decisions(tally), PrimitiveSteps(tally), InvalidRate(tally), StopCalls(tally)]
    return Measures(items), success if lenient else None


def outcome_label(outcome: Outcome | None, success: bool) -> str:
    """success / false_positive_stop (STOP outside the success distance) / budget_exhausted /
    decision_cap / gave_up (the chooser gave up)."""
    if success:
        return "success"
    return {Outcome.STOPPED: "false_positive_stop", Outcome.BUDGET: "budget_exhausted",
            Outcome.DECISION_CAP: "decision_cap"}.get(outcome, "gave_up")  # type: ignore[arg-type]
