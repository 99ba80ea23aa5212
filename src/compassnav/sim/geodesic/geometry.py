"""The free-cell polygon of one grid, and the cache that builds it once per grid content.

A :class:`GridGeometry` (full squares, the corners where shortest paths bend, and their
mutual visibility) depends on the grid only, not on the goal set, so every distance field of
a grid (every goal category of a scene) shares one. :class:`GeometryCache` is the bounded
LRU that keeps them; :func:`geometry_cache` is the process-wide one every
:class:`~compassnav.sim.geodesic.field.DistanceField` reads through, and the public handle
to it (a benchmark clears it to time a scene's first field cold).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from compassnav.sim.geodesic.kernels import visibility_matrix
from compassnav.sim.geodesic.keys import grid_fingerprint
from compassnav.sim.geodesic.params import GEOMETRY_CACHE_SIZE, VISIBILITY_TOLERANCE_CELLS
from compassnav.sim.navgrid import NavigableGrid


class GridGeometry:
    """The free-cell polygon of one grid: full dual squares, reflex corners, corner visibility.

    Independent of the goal set, so :class:`GeometryCache` builds it once per grid content and
    every field of that grid (every goal category of a scene) reuses it.
    """

    def __init__(self, grid: NavigableGrid) -> None:
        free = self.free = np.ascontiguousarray(grid.free, dtype=bool)
        self.full = free[:-1, :-1] & free[1:, :-1] & free[:-1, 1:] & free[1:, 1:]
        # The four squares around every cell centre (i, j): "ul" spans rows i-1..i, cols j-1..j.
        pad = np.pad(self.full, 1)
        ul, ur, dl, dr = pad[:-1, :-1], pad[:-1, 1:], pad[1:, :-1], pad[1:, 1:]
        count = ul.astype(np.int8) + ur + dl + dr
        # Corridor edges: 4-adjacent free centres with no full square on either side.
        right = np.zeros_like(free)
        right[:, :-1] = free[:, :-1] & free[:, 1:] & ~(ul[:, 1:] | dl[:, 1:])
        up = np.zeros_like(free)
        up[:-1] = free[:-1] & free[1:] & ~(dl[:-1] | dr[:-1])
        corridor_end = right | up
        corridor_end[:, 1:] |= right[:, :-1]
        corridor_end[1:] |= up[:-1]
        # Where a shortest path can bend: reflex corners (three squares of four), pinch points
        # (two diagonal squares) and the centres along one-cell-wide corridors.
        corner = (count == 3) | ((count == 2) & ((ul & dr) | (ur & dl))) | corridor_end
        rows, cols = np.nonzero(corner)
        self.corner_cells = np.stack([rows, cols], axis=1)
        self.corner_x = cols.astype(np.float64)
        self.corner_y = rows.astype(np.float64)
        self.corner_vis = visibility_matrix(
            self.full, self.free, self.corner_x, self.corner_y, VISIBILITY_TOLERANCE_CELLS
        )


class GeometryCache:
    """Bounded LRU of :class:`GridGeometry` keyed by grid content (:func:`grid_fingerprint`)."""

    def __init__(self, maxsize: int = GEOMETRY_CACHE_SIZE) -> None:
        if maxsize < 1:
            raise ValueError(f"cache maxsize must be >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self._geometries: OrderedDict[str, GridGeometry] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, grid: NavigableGrid) -> GridGeometry:
        """The geometry of ``grid``, built on a miss."""
        key = grid_fingerprint(grid)
        geo = self._geometries.get(key)
        if geo is None:
            self.misses += 1
            geo = self._geometries[key] = GridGeometry(grid)
            if len(self._geometries) > self.maxsize:
                self._geometries.popitem(last=False)
        else:
            self.hits += 1
            self._geometries.move_to_end(key)
        return geo

    def __len__(self) -> int:
        return len(self._geometries)

    def clear(self) -> None:
        self._geometries.clear()


_SHARED = GeometryCache()


def geometry_cache() -> GeometryCache:
    """The process-wide geometry cache every distance field reads through."""
    return _SHARED


def grid_geometry(grid: NavigableGrid) -> GridGeometry:
    """The (cached) :class:`GridGeometry` of ``grid``."""
    return _SHARED.get(grid)


def clear_geometry_cache() -> None:
    """Forget every cached geometry (the next field of each grid rebuilds its corner graph)."""
    _SHARED.clear()
