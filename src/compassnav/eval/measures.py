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

* ``steps``: the episode's step count as the scoring counts it: the primitive steps, plus
  one for STOP under ``habitat`` scoring (:class:`Steps`).

Two scorings (``eval.scoring``, :data:`SCORINGS`; README "Evaluation" has the table):

* ``paper`` (default): distance to goal = min(geodesic, Euclidean) metres to the nearest
  goal view point (the authors' code, docs/architecture.md "From the authors' code"),
  success = STOP with it below ``sim.success_distance`` (paper, Appendix "Standard
  Benchmarks and Tasks": STOP within 1 m of the goal in at most 500 steps); the steps are
  the primitive moves and turns (STOP costs nothing);
* ``habitat``: habitat-lab's ObjectNav measures (``habitat/tasks/nav/nav.py``):
  ``DistanceToGoal`` with ``distance_to: VIEW_POINTS`` is geodesic only
  (:class:`~compassnav.rollout.measures.GeodesicDistanceToGoal`), ``Success`` is 1 when
  STOP was called (``task.is_stop_called``) and ``distance_to_target < success_distance``,
  ``SPL`` = success x l / max(l, p) with l the ``DistanceToGoal`` at reset (the start's
  geodesic) and p the agent's travelled distance, ``SoftSPL`` from the same distance; and
  ``Env.step`` counts every action, STOP included, in ``_elapsed_steps``
  (``habitat/core/env.py``), so ``steps`` is one more for an episode that ended with STOP.
  The radius is habitat-lab's ObjectNav one, 0.1 m to the nearest view point
  (``habitat/config/habitat/task/objectnav.yaml``; ``eval.habitat_success_distance``),
  and the oracle Stop Agent stops by the same rule (geodesic, that radius: the evaluation's
  chooser builds its ground truth so); the episode sampler keeps ``sim.success_distance``
  (1 m). The budget needs no change:
  compassnav allows STOP with up to 499 primitive steps spent and none after 500, as
  habitat's STOP as the 500th step of ``max_episode_steps``.

The counting measures read an :class:`EvalTally` that the evaluation's chooser fills in
(the runner's :class:`~compassnav.rollout.measures.EpisodeState` carries poses only).
The outcome label is a function of the finished rollout: :func:`outcome_label`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, get_args

from compassnav.rollout.measures import (
    SPL,
    DistanceToGoal,
    EpisodeState,
    GeodesicDistanceToGoal,
    Measure,
    Measures,
    PathLength,
    SoftSPL,
    Success,
    within_success_distance,
)
from compassnav.rollout.runner import Outcome, Rollout

Scoring = Literal["paper", "habitat"]
"""How an episode is scored: the paper's (and the authors' code) or habitat-lab's (module doc)."""
SCORINGS: tuple[str, ...] = get_args(Scoring)

LENIENT_ENDINGS = (Outcome.STOPPED, Outcome.BUDGET, Outcome.DECISION_CAP)
"""Endings the authors' code scores by the final distance (not GAVE_UP: nothing ran)."""

OUTCOME_LABELS = ("success", "false_positive_stop", "budget_exhausted", "decision_cap", "gave_up")

HABITAT_OBJECTNAV_SUCCESS_DISTANCE = 0.1
"""habitat-lab's ObjectNav success radius: metres of geodesic to the nearest view point
(``habitat/config/habitat/task/objectnav.yaml``)."""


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


class Steps(_TallyMeasure):
    """The step count as the scoring counts it: primitive steps, plus STOP's one under
    ``habitat`` (habitat-lab's ``Env._update_step_stats`` counts every action)."""

    name = "steps"

    def __init__(self, tally: EvalTally, count_stop: bool) -> None:
        super().__init__(tally)
        self.count_stop = count_stop

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = float(self.tally.primitive_steps + int(self.count_stop and state.stopped))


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


def eval_measures(tally: EvalTally, lenient: bool = False, scoring: Scoring = "paper",
                  habitat_radius: float = HABITAT_OBJECTNAV_SUCCESS_DISTANCE) -> tuple[Measures, LenientSuccess | None]:
    """The rollout's measures plus the evaluation's, scored as ``scoring`` says (module doc);
    with ``lenient`` (paper scoring only) the success measure is :class:`LenientSuccess`
    (returned too, to be bound to the rollout)."""
    if scoring not in SCORINGS:
        raise ValueError(f"unknown scoring {scoring!r}; expected one of {list(SCORINGS)}")
    habitat = scoring == "habitat"
    if habitat and lenient:
        raise ValueError("habitat scoring requires STOP: it cannot be lenient")
    success = LenientSuccess() if lenient else Success(habitat_radius if habitat else None)
    distance = GeodesicDistanceToGoal() if habitat else DistanceToGoal()
    items = [distance, success, PathLength(), SPL(), SoftSPL(), Decisions(tally), PrimitiveSteps(tally),
             Steps(tally, count_stop=habitat), InvalidRate(tally), StopCalls(tally)]
    return Measures(items), success if lenient else None


def outcome_label(outcome: Outcome | None, success: bool) -> str:
    """success / false_positive_stop (STOP outside the success distance) / budget_exhausted /
    decision_cap / gave_up (the chooser gave up)."""
    if success:
        return "success"
    return {Outcome.STOPPED: "false_positive_stop", Outcome.BUDGET: "budget_exhausted",
            Outcome.DECISION_CAP: "decision_cap"}.get(outcome, "gave_up")  # type: ignore[arg-type]
