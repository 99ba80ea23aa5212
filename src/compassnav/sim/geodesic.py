"""Geodesic distance on the navigable grid: multi-source fast-marching distance fields.

This is the one place compassnav computes geodesic distance (DESIGN.md). A
:class:`DistanceField` holds, for every free cell centre of a :class:`NavigableGrid`,
the shortest-path length (metres) through free space to the nearest point of a goal
set (for ObjectNav: every view point of every instance of the goal category). One
field answers any number of queries with vectorised bilinear lookups, which is why
the oracle annotator builds one field per goal set instead of running per-query A*
(FACTS.md: ~30 ms per 500x500 field against 7-23 s of A* per episode).

Why fast marching, second order: it solves the eikonal equation |grad d| = 1, so its
paths are not bound to the 4/8/16 grid directions that give graph search its 2-10%
bias; its error halves with the cell size (0.9% mean at 5 cm, FACTS.md).

Why the seeding trick: an fmm front that starts at cell centres puts the zero level
set up to half a cell away from the true goal point. Instead, ``phi`` near the goals
is the straight-line distance to the nearest goal point minus ``SEED_RADIUS_CELLS``
cells, so the zero level set is a circle of that radius around each goal, placed at
sub-cell precision; the radius is then added back to the marched distance. Outside the
narrow seed band only the sign of ``phi`` matters to fmm, so it is set to a constant.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np
import skfmm
from scipy.spatial import cKDTree

from compassnav.sim.navgrid import NavigableGrid

FMM_ORDER = 2
"""scikit-fmm's second-order scheme (FACTS.md: 0.9% mean error at 5 cm vs 6% for Dijkstra)."""

SEED_RADIUS_CELLS = 1.0
"""Radius, in cells, of the zero level set drawn around each goal point (FACTS.md: "minus about
one cell"). It must exceed sqrt(2)/2 so the goal's own cell centre is inside (phi < 0)."""

SEED_BAND_CELLS = 3
"""Half-width, in cells, of the neighbourhood around each goal where phi is computed exactly;
fmm reads phi only next to sign changes, so a few cells beyond the seed radius suffice."""

SNAP_NEIGHBOURHOOD_CELLS = 1
"""A query point in a blocked cell snaps to the best free cell within this many cells (a landing
point that grazes the eroded obstacle margin); farther away it is unreachable (inf)."""

NEAR_GOAL_CELLS = 2.0
"""Within this many cells of a goal point a lookup also takes the straight-line distance to it:
bilinear interpolation cannot reproduce the cone tip of |x - goal| (it reads ~half a cell at the
goal itself), and so close to a goal the straight segment is the shortest path."""

DEFAULT_CACHE_SIZE = 32
"""Fields kept by :class:`DistanceFieldCache`; a 500x500 float64 field is 2 MB."""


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
    g = _as_points(goal_points)
    if len(g):
        g = g[np.lexsort((g[:, 1], g[:, 0]))]
    return hashlib.blake2b(np.ascontiguousarray(g).tobytes(), digest_size=16).hexdigest()


def _as_points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    if p.ndim == 1 and p.shape[0] == 2:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"expected (N, 2) points, got an array of shape {np.shape(points)}")
    return p


class DistanceField:
    """Geodesic distance from every free cell centre to the nearest goal point.

    ``values[i, j]`` is metres for reachable free cells and ``inf`` for blocked or
    unreachable cells. Goal points outside free space still seed the field where their
    seed circle reaches free cells; goal points farther from free space are ignored.
    """

    def __init__(self, grid: NavigableGrid, goal_points: np.ndarray) -> None:
        self.grid = grid
        self.goal_points = _as_points(goal_points)
        self.values = self._march()
        self._goal_tree = cKDTree(self.goal_points) if len(self.goal_points) else None

    # -- construction -------------------------------------------------------------------
    def _seed_phi(self) -> np.ndarray:
        """phi = (distance to nearest goal point) - seed radius near goals, +band elsewhere."""
        grid = self.grid
        cell = grid.cell_size
        h, w = grid.shape
        radius = SEED_RADIUS_CELLS * cell
        far = (SEED_BAND_CELLS + 1) * cell
        phi = np.full((h, w), far, dtype=np.float64)
        if len(self.goal_points) == 0:
            return phi
        # Continuous (row, col) coordinates of the goals in cell-centre units.
        gc = (self.goal_points[:, 0] - grid.origin[0]) / cell - 0.5
        gr = (self.goal_points[:, 1] - grid.origin[1]) / cell - 0.5
        base_r = np.round(gr).astype(np.int64)
        base_c = np.round(gc).astype(np.int64)
        offs = np.arange(-SEED_BAND_CELLS, SEED_BAND_CELLS + 1)
        dr, dc = np.meshgrid(offs, offs, indexing="ij")
        rows = (base_r[:, None] + dr.ravel()[None, :]).ravel()
        cols = (base_c[:, None] + dc.ravel()[None, :]).ravel()
        dist = np.hypot(
            (rows - np.repeat(gr, dr.size)) * cell,
            (cols - np.repeat(gc, dc.size)) * cell,
        )
        ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        np.minimum.at(phi, (rows[ok], cols[ok]), dist[ok] - radius)
        return phi

    def _march(self) -> np.ndarray:
        grid = self.grid
        free = np.asarray(grid.free, dtype=bool)
        values = np.full(free.shape, np.inf, dtype=np.float64)
        phi = self._seed_phi()
        seeded = free & (phi < 0.0)
        if not seeded.any():
            return values  # no goal reaches free space: everything is unreachable
        if seeded.sum() == free.sum():
            # Every free cell is inside a seed circle: no front to march, phi is exact.
            values[free] = phi[free] + SEED_RADIUS_CELLS * grid.cell_size
            return values
        masked = np.ma.MaskedArray(phi, mask=~free)
        marched = skfmm.distance(masked, dx=grid.cell_size, order=FMM_ORDER)
        reached = free & ~np.ma.getmaskarray(marched)
        data = np.ma.getdata(marched)
        # Inside the seed circles fmm returns the negative distance to the circle; adding the
        # radius back turns both sides into distance-to-goal-point.
        values[reached] = data[reached] + SEED_RADIUS_CELLS * grid.cell_size
        np.maximum(values, 0.0, out=values)
        return values

    # -- queries -------------------------------------------------------------------------
    def lookup(self, points: np.ndarray) -> np.ndarray:
        """(N,) geodesic metres at continuous (N, 2) world points; ``inf`` if unreachable.

        Bilinear interpolation between the four surrounding cell centres, renormalised over
        the finite ones so a point next to an obstacle never mixes in ``inf``. A point in a
        blocked cell takes the best free cell within ``SNAP_NEIGHBOURHOOD_CELLS`` (its value
        plus the straight step to that cell centre), else ``inf``; so does a free cell whose
        own value is unreachable. Points outside the grid are ``inf``.
        """
        p = _as_points(points)
        n = len(p)
        out = np.full(n, np.inf, dtype=np.float64)
        if n == 0:
            return out
        grid = self.grid
        cell = grid.cell_size
        vals = self.values
        h, w = vals.shape
        finite = np.isfinite(p).all(axis=1)  # NaN / inf queries are simply unreachable
        p = np.where(finite[:, None], p, 0.0)
        u = (p[:, 0] - grid.origin[0]) / cell - 0.5  # continuous col
        v = (p[:, 1] - grid.origin[1]) / cell - 0.5  # continuous row
        own_c = np.floor(u + 0.5).astype(np.int64)
        own_r = np.floor(v + 0.5).astype(np.int64)
        inside = finite & (own_r >= 0) & (own_r < h) & (own_c >= 0) & (own_c < w)
        own_val = np.full(n, np.inf)
        own_val[inside] = vals[own_r[inside], own_c[inside]]
        good = inside & np.isfinite(own_val)

        # Bilinear over the finite corners of the surrounding 2x2 block.
        if good.any():
            ug, vg = u[good], v[good]
            c0 = np.floor(ug).astype(np.int64)
            r0 = np.floor(vg).astype(np.int64)
            fu, fv = ug - c0, vg - r0
            acc = np.zeros(len(ug))
            wsum = np.zeros(len(ug))
            for dr, dc, wt in (
                (0, 0, (1 - fv) * (1 - fu)),
                (0, 1, (1 - fv) * fu),
                (1, 0, fv * (1 - fu)),
                (1, 1, fv * fu),
            ):
                rr, cc = r0 + dr, c0 + dc
                ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
                val = np.full(len(ug), np.inf)
                val[ok] = vals[rr[ok], cc[ok]]
                fin = np.isfinite(val)
                acc[fin] += wt[fin] * val[fin]
                wsum[fin] += wt[fin]
            # The own cell is finite, so wsum > 0 unless the point sits exactly on a corner
            # whose weight is 0 for the own cell; fall back to the own cell value then.
            res = np.where(wsum > 0, acc / np.where(wsum > 0, wsum, 1.0), own_val[good])
            out[good] = self._euclidean_bounds(p[good], res, cell)

        # Snap: blocked (or unreachable) own cell, look at the neighbourhood.
        snap = inside & ~good
        if snap.any():
            idx = np.nonzero(snap)[0]
            best = np.full(len(idx), np.inf)
            k = SNAP_NEIGHBOURHOOD_CELLS
            for dr in range(-k, k + 1):
                for dc in range(-k, k + 1):
                    if dr == 0 and dc == 0:
                        continue
                    rr, cc = own_r[idx] + dr, own_c[idx] + dc
                    ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
                    val = np.full(len(idx), np.inf)
                    val[ok] = vals[rr[ok], cc[ok]]
                    cx = grid.origin[0] + (cc + 0.5) * cell
                    cy = grid.origin[1] + (rr + 0.5) * cell
                    cand = val + np.hypot(p[idx, 0] - cx, p[idx, 1] - cy)
                    np.minimum(best, cand, out=best)
            fin = np.isfinite(best)
            best[fin] = self._euclidean_bounds(p[idx[fin]], best[fin], cell)
            out[idx] = best
        return out

    def _euclidean_bounds(self, p: np.ndarray, d: np.ndarray, cell: float) -> np.ndarray:
        """Apply what the straight line to the nearest goal proves about the geodesic.

        The geodesic is never shorter than the straight line, so the interpolated value is
        raised to it (bilinear reads of a min-of-cones field dip below it on the ridges
        between goals). Within NEAR_GOAL_CELLS of a goal the straight line is taken as the
        answer: bilinear interpolation cannot reproduce the cone tip.
        """
        if self._goal_tree is None:
            return d
        d_goal, _ = self._goal_tree.query(p)
        return np.where(d_goal <= NEAR_GOAL_CELLS * cell, d_goal, np.maximum(d, d_goal))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return self.lookup(points)

    @property
    def reachable(self) -> np.ndarray:
        """(H, W) bool: free cells with a finite distance."""
        return np.isfinite(self.values)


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
