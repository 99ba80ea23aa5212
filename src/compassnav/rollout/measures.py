"""Episode measures in habitat-lab's shape: each a small class with ``reset`` and ``update``.

One definition of each for the whole package: GenData's manifest, ``compassnav decide``,
the reliability tests and evaluation all read these. As in habitat-lab
(``habitat/tasks/nav/nav.py``), a measure may depend on others (``requires``), which are
updated before it; :class:`Measures` checks the order once, when it is built.

Definitions (habitat-lab's, with the paper's success radius; docs/architecture.md, "From
habitat-lab" and "From the authors' code"):

* ``distance_to_goal``: min(geodesic, Euclidean) metres from the agent to the nearest goal
  view point (the authors' scoring), recomputed only when the agent moved;
  (:class:`GeodesicDistanceToGoal`: geodesic only, habitat-lab's, for ``eval.scoring=habitat``);
* ``success``: 1 if the episode ended with STOP within the success distance (an oracle
  rollout's automatic stop counts as its STOP), else 0; "within" is
  :func:`within_success_distance`, the one success test of the package;
* ``path_length``: metres the agent actually travelled (sum of its primitive displacements);
* ``spl``: S * l / max(l, p), l = the episode's start geodesic, p = ``path_length``;
* ``soft_spl``: max(0, 1 - d / l) * l / max(l, p) with the final ``distance_to_goal`` d.

Over many episodes a measure is averaged by :func:`mean_measures` (SR is the mean of
``success``, SPL the mean of ``spl``): evaluation's results and a dataset's rollout SR /
SPL average the same way.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from compassnav.decision.oracle import EpisodeOracle
from compassnav.sim.types import Episode, Pose


def within_success_distance(distance: float, success_distance: float) -> bool:
    """The success test: ``distance`` (min(geodesic, Euclidean) metres to the nearest goal
    view point, :meth:`EpisodeOracle.goal_distance`) is strictly below ``success_distance``
    (the paper's "within 1 m"; habitat-lab's ``distance_to_target < success_distance``).
    Measures, the oracle's automatic stop, the oracle Stop Agent and the relay all ask this."""
    return bool(distance < success_distance)


@dataclass
class EpisodeState:
    """What measures read: the episode, its oracle and where the agent is now."""

    episode: Episode
    oracle: EpisodeOracle
    success_distance: float
    pose: Pose
    moved: float = 0.0  # metres travelled by the last update's action
    stopped: bool = False  # the episode ended with STOP


class Measure(ABC):
    """One number about an episode, reset at its start and updated after every action."""

    name: ClassVar[str]
    requires: ClassVar[tuple[str, ...]] = ()
    value: float = math.nan

    @abstractmethod
    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None: ...

    @abstractmethod
    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None: ...


class DistanceToGoal(Measure):
    name = "distance_to_goal"

    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self._at: Pose | None = None
        self.update(state, done)

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        if self._at != state.pose:  # habitat: recomputed only when the agent moved
            self._at = state.pose
            self.value = state.oracle.goal_distance(state.pose)


class GeodesicDistanceToGoal(DistanceToGoal):
    """``distance_to_goal`` as habitat-lab measures it: geodesic only, to the nearest goal
    view point (``habitat/tasks/nav/nav.py``, ``DistanceToGoal`` with ``distance_to:
    VIEW_POINTS``, ObjectNav's setting in ``habitat/config/habitat/task/objectnav.yaml``);
    :meth:`EpisodeOracle.geodesic_goal_distance`. Success and soft SPL read it in its place."""

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        if self._at != state.pose:
            self._at = state.pose
            self.value = state.oracle.geodesic_goal_distance(state.pose)


class Success(Measure):
    """STOP within the success radius: the simulator's ``success_distance`` unless the
    scoring names its own (``radius``: habitat-lab's 0.1 m under ``eval.scoring=habitat``)."""

    name = "success"
    requires = ("distance_to_goal",)

    def __init__(self, radius: float | None = None) -> None:
        self.radius = radius

    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = 0.0

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        radius = state.success_distance if self.radius is None else self.radius
        within = within_success_distance(done["distance_to_goal"].value, radius)
        self.value = float(state.stopped and within)


class PathLength(Measure):
    name = "path_length"

    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = 0.0

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value += state.moved


def _efficiency(state: EpisodeState, done: Mapping[str, Measure]) -> tuple[float, float]:
    """(l, l / max(l, p)): the episode's start geodesic l and the path-length factor of SPL;
    (l, 0) when l is unusable (no finite, positive start distance)."""
    shortest, path = float(state.episode.geodesic_distance), done["path_length"].value
    if not math.isfinite(shortest) or shortest <= 0.0:
        return shortest, 0.0
    return shortest, shortest / max(shortest, path)


class SPL(Measure):
    name = "spl"
    requires = ("success", "path_length")

    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = 0.0

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = done["success"].value * _efficiency(state, done)[1]


class SoftSPL(Measure):
    name = "soft_spl"
    requires = ("distance_to_goal", "path_length")

    def reset(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        self.value = 0.0

    def update(self, state: EpisodeState, done: Mapping[str, Measure]) -> None:
        shortest, factor = _efficiency(state, done)
        soft = max(0.0, 1.0 - done["distance_to_goal"].value / shortest) if factor > 0.0 else 0.0
        self.value = soft * factor


def default_measures() -> list[Measure]:
    """The navigation measures every rollout reports, in dependency order."""
    return [DistanceToGoal(), Success(), PathLength(), SPL(), SoftSPL()]


class Measures:
    """An ordered set of measures, reset and updated together."""

    def __init__(self, measures: Iterable[Measure] | None = None) -> None:
        self._items: dict[str, Measure] = {}
        for m in default_measures() if measures is None else measures:
            missing = [r for r in m.requires if r not in self._items]
            if missing:
                raise ValueError(f"measure {m.name!r} needs {missing} listed before it")
            if m.name in self._items:
                raise ValueError(f"measure {m.name!r} listed twice")
            self._items[m.name] = m

    def reset(self, state: EpisodeState) -> None:
        for m in self._items.values():
            m.reset(state, self._items)

    def update(self, state: EpisodeState) -> None:
        for m in self._items.values():
            m.update(state, self._items)

    def __getitem__(self, name: str) -> float:
        return self._items[name].value

    def values(self) -> dict[str, float]:
        return {name: m.value for name, m in self._items.items()}


def mean_measures(episodes: Sequence[Mapping[str, Any]], names: Iterable[str]) -> dict[str, float]:
    """The mean of each measure in ``names`` over per-episode records (``success`` as 0/1):
    the one averaging of the package (habitat-lab's benchmark means each metric over the
    episodes). No episodes: every mean is 0."""
    n = len(episodes)
    return {name: sum(float(e[name]) for e in episodes) / n if n else 0.0 for name in names}
