"""Step 1 of the decision loop, "perceive", defined once.

Mark the frame's floor on the explored map and propose candidates
(:func:`~compassnav.decision.apm.perceive`, with the APM resolved for the agent's radius),
then, with the episode's oracle, annotate every candidate with its geodesic distance and
find the optimal one. The episode runner (GenData, distillation, ``decide``, evaluation)
and the server's sessions (a robot's frames; annotated only beside a simulator) both call
:func:`perceive_step`, so what the server and an evaluation perceive cannot drift.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compassnav.decision.actions import Candidate
from compassnav.decision.apm import perceive
from compassnav.decision.choice import DecisionView
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.oracle import EpisodeOracle, optimal_id
from compassnav.sim.types import Camera, Episode, Observation, Pose


@dataclass(frozen=True)
class Perception:
    """One decision's perception at ``pose``: the candidates and, with an oracle, their
    geodesic distances (None: unreachable) and the optimal candidate's id."""

    pose: Pose
    explored: ExploredMap  # already marked with the frame
    candidates: list[Candidate]
    distances: list[float | None] | None = None  # None: no oracle (a robot)
    optimal_id: int | None = None

    def view(self, episode: Episode, step: int, observation: Observation, steps_used: int) -> DecisionView:
        """The :class:`DecisionView` of this perception (annotated: needs the oracle)."""
        if self.distances is None:
            raise ValueError("a decision view needs the oracle's distances: perceive with the episode's oracle")
        return DecisionView(episode, step, self.pose, observation, self.explored, self.candidates, self.distances,
                            self.optimal_id, steps_used)


def perceive_step(depth: np.ndarray, camera: Camera, pose: Pose, explored: ExploredMap,
                  apm: ActionProposalConfig, oracle: EpisodeOracle | None = None) -> Perception:
    """Perceive the frame (``depth`` at ``pose``; ``apm`` resolved for the agent,
    :meth:`ActionProposalConfig.for_agent`) and, with ``oracle``, annotate the candidates
    at their landing points."""
    cands = perceive(depth, camera, pose, explored, apm)
    if oracle is None:
        return Perception(pose, explored, cands)
    dists = oracle.annotate(cands, pose)
    return Perception(pose, explored, cands, dists, optimal_id(cands, dists))
