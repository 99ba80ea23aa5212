"""Where distance fields are kept: a bounded LRU keyed by grid content and goal set.

:class:`DistanceFieldCache` is the public cache of fields; each field's goal-independent
part (the corner visibility graph) is kept by :func:`~compassnav.sim.geodesic.geometry.geometry_cache`.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from compassnav.sim.geodesic.field import DistanceField
from compassnav.sim.geodesic.keys import goal_fingerprint, grid_fingerprint
from compassnav.sim.geodesic.params import DEFAULT_CACHE_SIZE
from compassnav.sim.navgrid import NavigableGrid


class DistanceFieldCache:
    """Bounded LRU of :class:`DistanceField` keyed by (grid content, goal point set).

    Data generation asks for the same goal set at every step of an episode, and every
    episode of a scene with the same category; one field per (scene, goal set) is built
    once and reused.
    """

    def __init__(self, maxsize: int = DEFAULT_CACHE_SIZE) -> None:
        if maxsize < 1:
            raise ValueError(f"cache maxsize must be >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self._fields: OrderedDict[tuple[str, str], DistanceField] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def key(self, grid: NavigableGrid, goal_points: np.ndarray) -> tuple[str, str]:
        return grid_fingerprint(grid), goal_fingerprint(goal_points)

    def get(self, grid: NavigableGrid, goal_points: np.ndarray) -> DistanceField:
        """The field for this grid and goal set, built on a miss."""
        k = self.key(grid, goal_points)
        field = self._fields.get(k)
        if field is not None:
            self.hits += 1
            self._fields.move_to_end(k)
            return field
        self.misses += 1
        field = DistanceField(grid, goal_points)
        self._fields[k] = field
        if len(self._fields) > self.maxsize:
            self._fields.popitem(last=False)
        return field

    def __len__(self) -> int:
        return len(self._fields)

    def clear(self) -> None:
        self._fields.clear()


def geodesic_distance(
    grid: NavigableGrid,
    points: np.ndarray,
    goal_points: np.ndarray,
    cache: DistanceFieldCache | None = None,
) -> np.ndarray:
    """(N,) geodesic metres from each point to the nearest goal point (inf if unreachable)."""
    field = cache.get(grid, goal_points) if cache is not None else DistanceField(grid, goal_points)
    return field.lookup(points)
