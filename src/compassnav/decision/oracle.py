"""Oracle annotator: the geodesic distance to the goal of every candidate's landing point.

Compass-Data labels *every* candidate, not only the best one (paper §3.1, App. C.2):
each landing point (computed from the current pose, as the paper does) gets its
shortest-path distance to the nearest goal view point. The paper runs an A* planner per
candidate; here one multi-source distance field per goal set answers all candidates of
the whole episode with vectorised lookups (benchmarks/README.md, "Oracle annotation":
bench_oracle.py measures 33 ms per episode against ~18 s of per-candidate A*, and exact where
8-connected A* is ~4.8% long). Unreachable points -> ``None``.

The turn-around action (id 0) does not move the agent, so its landing point is the
current position and its distance is the agent's own distance to the goal.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from compassnav.decision.actions import Candidate, landing_points
from compassnav.decision.controller import dry_run, execute
from compassnav.sim.geodesic import DistanceField, DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Pose


@runtime_checkable
class DistanceLookup(Protocol):
    """Anything with vectorised ``lookup(points) -> (N,) metres`` (inf = unreachable)."""

    def lookup(self, points: np.ndarray) -> np.ndarray: ...


def _to_optional(values: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(float(v)) else None for v in np.asarray(values, dtype=np.float64)]


def distances_at(points: np.ndarray, field: DistanceLookup) -> np.ndarray:
    """(N,) geodesic metres from ``points`` to the field's goal set (inf if unreachable)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0, dtype=np.float64)
    d = np.asarray(field.lookup(pts), dtype=np.float64).reshape(-1)
    if d.shape != (len(pts),):
        raise ValueError(f"distance source returned {d.shape} values for {len(pts)} points")
    return d


def reached_points(by: Simulator | Kinematics, candidates: list[Candidate], pose: Pose) -> np.ndarray:
    """(N, 2) positions actually reached by executing each candidate from ``pose``.

    With :class:`Kinematics` (e.g. ``sim.kinematics``) the controller is dry-run on it
    (:func:`~compassnav.decision.controller.dry_run`: no rendering, and exactly where the
    simulator would end). With a simulator each candidate is executed from a fresh
    ``reset_to(pose)`` and the agent is put back at ``pose`` afterwards (one rendered step
    per primitive; the check that the dry run agrees).
    """
    if isinstance(by, Kinematics):
        ends = (dry_run(by, pose, c.action) for c in candidates)
        return np.array([[p.x, p.y] for p in ends], dtype=np.float64).reshape(-1, 2)
    scene = by.scene_id
    out = np.zeros((len(candidates), 2), dtype=np.float64)
    try:
        for k, cand in enumerate(candidates):
            by.reset_to(scene, pose)
            final = execute(by, cand.action).final_pose
            out[k] = (final.x, final.y)
    finally:
        by.reset_to(scene, pose)
    return out


def annotate(
    candidates: list[Candidate],
    pose: Pose,
    field: DistanceLookup,
    reached_by: Simulator | Kinematics | None = None,
) -> list[float | None]:
    """Geodesic metres from each candidate's landing point to the nearest goal point.

    ``field`` is a :class:`~compassnav.sim.geodesic.DistanceField` built for the episode's
    goal set (one per episode: every candidate of every step is a lookup). By default landing points are the candidates'
    ``landing`` (from the current pose, as in the paper); with ``reached_by`` they are
    the points the controller actually reaches, in that simulator or dry-run on those
    kinematics (whole turns, whole forward steps, stops at walls).
    Unreachable -> ``None``. The result is aligned with ``candidates``.
    """
    if not candidates:
        return []
    pts = reached_points(reached_by, candidates, pose) if reached_by is not None else landing_points(candidates)
    return _to_optional(distances_at(pts, field))


def optimal_id(candidates: list[Candidate], distances: list[float | None]) -> int | None:
    """Id of the candidate nearest to the goal (ties: lower id); None if all unreachable."""
    if len(candidates) != len(distances):
        raise ValueError(f"{len(candidates)} candidates but {len(distances)} distances")
    best: tuple[float, int] | None = None
    for cand, dist in zip(candidates, distances, strict=True):
        if dist is None:
            continue
        key = (float(dist), int(cand.id))
        if best is None or key < best:
            best = key
    return None if best is None else best[1]


class EpisodeOracle:
    """One distance field for an episode's goal set, reused for every step.

    Pass a shared :class:`~compassnav.sim.geodesic.DistanceFieldCache` to reuse fields
    across episodes of the same scene and goal category.
    """

    def __init__(self, grid: NavigableGrid, goal_points: np.ndarray, cache: DistanceFieldCache | None = None) -> None:
        g = np.asarray(goal_points, dtype=np.float64).reshape(-1, 2)
        if len(g) == 0:
            raise ValueError("EpisodeOracle needs at least one goal point")
        self.goal_points = g
        self.field: DistanceField = cache.get(grid, g) if cache is not None else DistanceField(grid, g)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) geodesic metres (inf = unreachable)."""
        return distances_at(points, self.field)

    def annotate(
        self,
        candidates: list[Candidate],
        pose: Pose,
        reached_by: Simulator | Kinematics | None = None,
    ) -> list[float | None]:
        return annotate(candidates, pose, self.field, reached_by=reached_by)

    def geodesic_goal_distance(self, pose: Pose) -> float:
        """Geodesic metres from ``pose`` to the nearest goal point (inf = unreachable):
        habitat-lab's ``DistanceToGoal`` with ``distance_to: VIEW_POINTS``
        (``habitat/tasks/nav/nav.py``), the distance of ``eval.scoring=habitat``."""
        return float(self.distance(np.array([[pose.x, pose.y]]))[0])

    def goal_distance(self, pose: Pose) -> float:
        """min(geodesic, Euclidean) metres from ``pose`` to the nearest goal point: the
        authors' success distance (docs/architecture.md, "From the authors' code"); the Euclidean term matters only where the
        straight line is shorter than the grid path, right next to a goal."""
        p = np.array([[pose.x, pose.y]])
        geo = float(self.distance(p)[0])
        euc = float(np.min(np.hypot(*(self.goal_points - p).T)))
        return min(geo, euc)
