"""What a simulator knows about one decision, built in one place.

The oracle policy, the oracle stop and the step logs need the ground truth of a decision:
the oracle's distance of every candidate, the agent's distance to the goal, the instance
mask of the frame. Evaluation (:class:`~compassnav.eval.chooser.EvalChooser`) and the
server beside a simulator (:mod:`compassnav.serve.session`) both build it with
:meth:`GroundTruth.of` from the decision's :class:`~compassnav.decision.choice.DecisionView`
and the episode's oracle, so the two cannot drift. A robot has none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from compassnav.decision.actions import Candidate
from compassnav.decision.choice import DecisionView
from compassnav.decision.oracle import EpisodeOracle
from compassnav.sim.types import Pose


@dataclass(frozen=True)
class GroundTruth:
    """What a simulator knows about one decision (oracle policy, oracle stop, logs)."""

    distances: list[float | None]  # geodesic metres from each candidate's landing point
    goal_distance: float  # from the agent to the nearest goal view point
    success_distance: float
    instance: np.ndarray | None  # per-pixel object ids of the frame
    goal_object_ids: tuple[int, ...]
    annotate: Callable[[list[Candidate], Pose], list[float | None]]  # distances of other candidates (default arrows)

    @classmethod
    def of(cls, view: DecisionView, oracle: EpisodeOracle, success_distance: float,
           geodesic_only: bool = False) -> GroundTruth:
        """The ground truth of ``view`` (annotated by ``oracle``, its episode's oracle); the
        goal distance is the authors' min(geodesic, Euclidean), or with ``geodesic_only``
        habitat-lab's (``eval.scoring=habitat``)."""
        goal = oracle.geodesic_goal_distance(view.pose) if geodesic_only else oracle.goal_distance(view.pose)
        return cls(view.distances, goal, success_distance, view.observation.instance,
                   tuple(view.episode.goal_object_ids), oracle.annotate)
