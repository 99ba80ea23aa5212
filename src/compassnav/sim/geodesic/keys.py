"""Content keys of grids and goal sets: what the caches of fields and geometries are keyed by."""

from __future__ import annotations

import hashlib

import numpy as np

from compassnav.sim.navgrid import NavigableGrid


def grid_fingerprint(grid: NavigableGrid) -> str:
    """Content hash of a grid (free mask, origin, cell size): the cache key's grid part.

    Content, not ``id()``: two simulators loading the same house share fields, and a freed
    grid's recycled ``id`` can never return a stale field.
    """
    h = hashlib.blake2b(digest_size=16)
    free = np.ascontiguousarray(grid.free, dtype=bool)
    h.update(np.asarray(free.shape, dtype=np.int64).tobytes())
    h.update(np.packbits(free).tobytes())
    h.update(
        np.asarray([grid.origin[0], grid.origin[1], grid.cell_size], dtype=np.float64).tobytes()
    )
    return h.hexdigest()


def goal_fingerprint(goal_points: np.ndarray) -> str:
    """Order-independent hash of a goal point set (the cache key's goal part)."""
    g = as_points(goal_points)
    if len(g):
        g = g[np.lexsort((g[:, 1], g[:, 0]))]
    return hashlib.blake2b(np.ascontiguousarray(g).tobytes(), digest_size=16).hexdigest()


def as_points(points: np.ndarray) -> np.ndarray:
    """``points`` as a float64 (N, 2) array (one point may be given as a pair; empty -> (0, 2))."""
    p = np.asarray(points, dtype=np.float64)
    if p.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    if p.ndim == 1 and p.shape[0] == 2:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"expected (N, 2) points, got an array of shape {np.shape(points)}")
    return p
