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

Why the field is only a guide: fast marching runs long. Against the exact shortest path
through the free cells its values were biased long (an outside check of the oracle's
labels: +1.3% on average, 83% of candidates too long, 12-17% just outside the near-goal
zone, 2 of 243 optimal labels flipped), because bilinear reads overshoot the cone tips
around goal points and obstacle corners and the front's error grows past each corner. So
lookups are *exact* on the free-cell geometry:

* The domain is the polygon through the free cell centres (the one
  :func:`compassnav.sim.geodesic_reference.free_region_from_grid` builds): the union of the
  closed squares spanned by 2x2 blocks of free cell centres ("full squares"), plus the
  segments joining 4-adjacent free centres beside no full square (one-cell-wide
  corridors, which fmm also marches along).
* In such a domain the shortest path from a point is a straight segment to its first
  *anchor* (a goal point, or a place where paths bend: reflex corners, pinch points where
  two full squares touch only at a centre, corridor centres), then the shortest path from
  that anchor. So ``d(q) = min over anchors a visible from q of |q - a| + D(a)``: the
  first visible anchor in ascending order of ``|q - a| + D(a)`` is exact. Visibility is an
  exact walk over the lattice squares a segment crosses (numba).
* Anchor distances ``D`` are exact too: goal points have 0, corners get a Dijkstra over the
  corner visibility graph (built once per grid and cached), started from the goals each
  corner sees.
* The fmm value ``F`` says where to look: anchors whose key is far below ``F`` cannot be
  visible (a visible anchor's key is at least ``d``), so only anchors with a key within
  ``GUIDE_REL_MARGIN`` / ``GUIDE_ABS_MARGIN_CELLS`` of ``F`` are tested. That keeps a field
  plus ~2,500 lookups in the tens of milliseconds. Every answer is the length of a real
  path, so a guide that is off by more than the margin can only make it longer, never
  shorter; points the exact step cannot place (no domain point within
  ``SNAP_NEIGHBOURHOOD_CELLS``, or no visible anchor in the band) keep the fmm value.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict

import numba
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

GUIDE_REL_MARGIN = 0.005
"""Relative part of the half-width of the band of anchor keys tested around the fmm value.
Measured on 12 houses x 2,500 points: the fmm value is off the exact distance by at most 1.7
cells (-0.8 to +1.7), whatever the path length, so the band is mostly absolute; this term only
guards longer paths on bigger floors. Every anchor key below the band is a visibility test
saved, and that is most of the lookup time."""

GUIDE_ABS_MARGIN_CELLS = 2.5
"""Absolute part of that half-width, in cells: ~1.5 x the largest fmm error measured (1.7
cells, where bilinear reads overshoot the cone tips of goals and corners)."""

VISIBILITY_TOLERANCE_CELLS = 1e-6
"""A segment within this many cells of a grid line counts as running along it (both squares
beside it may cover it): corners and goals sit exactly on cell centres, so paths graze corners
and run along walls. Same role and size as ``geodesic_reference.VISIBILITY_TOLERANCE_M``
(1e-7 m = 2e-6 cells at 5 cm)."""

PRECHECK_SPACING_CELLS = 3.0
"""Before walking every square a segment crosses, visibility tests points along it at halving
spacing down to this many cells: after erosion by the agent radius walls and furniture are
several cells thick, so a blocked segment is usually rejected after a few point tests."""

GEOMETRY_CACHE_SIZE = 8
"""Grids whose corner visibility graph is kept (keyed by content): data generation visits a
scene's episodes together, so a handful covers the scenes in flight."""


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


# -- exact geometry of the free-cell polygon (numba kernels) ----------------------------------
# Lattice coordinates: x = continuous column, y = continuous row, cell centre (i, j) at (j, i).
# full[r, c] is True when the square spanned by the centres (r..r+1, c..c+1) is in the polygon.


@numba.njit(cache=True, inline="always")
def _full_at(full: np.ndarray, r: int, c: int) -> bool:
    return 0 <= r < full.shape[0] and 0 <= c < full.shape[1] and full[r, c]


@numba.njit(cache=True)
def _covered(full: np.ndarray, free: np.ndarray, x: float, y: float, tol: float) -> bool:
    """Whether lattice point (x, y) lies in the domain: the closed full squares, plus the
    segments joining 4-adjacent free cell centres (one-cell-wide corridors) and free centres."""
    rx = math.floor(x + 0.5)
    ry = math.floor(y + 0.5)
    on_x = abs(x - rx) <= tol
    on_y = abs(y - ry) <= tol
    if on_x and on_y:  # a lattice vertex: any of its four squares, or a free centre
        r, c = int(ry), int(rx)
        return _full_at(free, r, c)
    if on_y:  # on a horizontal lattice line: the square above or below, or a corridor edge
        r, c = int(ry), int(math.floor(x))
        return (
            _full_at(full, r - 1, c)
            or _full_at(full, r, c)
            or (_full_at(free, r, c) and _full_at(free, r, c + 1))
        )
    if on_x:
        r, c = int(math.floor(y)), int(rx)
        return (
            _full_at(full, r, c - 1)
            or _full_at(full, r, c)
            or (_full_at(free, r, c) and _full_at(free, r + 1, c))
        )
    return _full_at(full, int(math.floor(y)), int(math.floor(x)))


@numba.njit(cache=True)
def _visible(full: np.ndarray, free: np.ndarray, px: float, py: float, qx: float, qy: float, tol: float) -> bool:
    """Whether the segment p-q lies in the polygon: every piece between consecutive lattice-line
    crossings is tested at its midpoint (pieces along a lattice line accept either side)."""
    dx = qx - px
    dy = qy - py
    length = math.hypot(dx, dy)
    if length <= tol:
        return _covered(full, free, px, py, tol)
    # Cheap rejection first: points at halves, quarters, eighths... of the segment must be in
    # the domain; most segments that leave it cross an obstacle several cells wide.
    parts = 2
    while length / parts >= PRECHECK_SPACING_CELLS:
        for k in range(1, parts, 2):
            t = k / parts
            if not _covered(full, free, px + t * dx, py + t * dy, tol):
                return False
        parts *= 2
    if dx > 0.0:
        kx, sx = math.floor(px) + 1.0, 1.0
    elif dx < 0.0:
        kx, sx = math.ceil(px) - 1.0, -1.0
    else:
        kx, sx = 0.0, 0.0
    if dy > 0.0:
        ky, sy = math.floor(py) + 1.0, 1.0
    elif dy < 0.0:
        ky, sy = math.ceil(py) - 1.0, -1.0
    else:
        ky, sy = 0.0, 0.0
    tx = (kx - px) / dx if sx != 0.0 else math.inf
    ty = (ky - py) / dy if sy != 0.0 else math.inf
    t_eps = tol / length
    t = 0.0
    while True:
        tn = min(tx, ty, 1.0)
        if tn - t > t_eps:
            tm = 0.5 * (t + tn)
            if not _covered(full, free, px + tm * dx, py + tm * dy, tol):
                return False
        if tn >= 1.0:
            return True
        if tx <= tn:
            kx += sx
            tx = (kx - px) / dx
        if ty <= tn:
            ky += sy
            ty = (ky - py) / dy
        t = tn


@numba.njit(cache=True)
def _visibility_matrix(full: np.ndarray, free: np.ndarray, xs: np.ndarray, ys: np.ndarray, tol: float) -> np.ndarray:
    """(K, K) mutual visibility of K lattice points."""
    k = len(xs)
    vis = np.zeros((k, k), dtype=np.bool_)
    for i in range(k):
        vis[i, i] = True
        for j in range(i + 1, k):
            if _visible(full, free, xs[i], ys[i], xs[j], ys[j], tol):
                vis[i, j] = True
                vis[j, i] = True
    return vis


@numba.njit(cache=True)
def _snap_into(
    full: np.ndarray, free: np.ndarray, xs: np.ndarray, ys: np.ndarray, reach: int, tol: float
):
    """Nearest domain point to each lattice point, among the full squares and corridor edges
    with a corner within ``reach`` cells of its own cell; the point itself if covered. (N,) x,
    y, and the snap distance (0 if covered, inf if nothing is that close)."""
    n = len(xs)
    ox = xs.copy()
    oy = ys.copy()
    dist = np.full(n, math.inf)
    for i in range(n):
        x, y = xs[i], ys[i]
        if _covered(full, free, x, y, tol):
            dist[i] = 0.0
            continue
        own_r = int(math.floor(y + 0.5))
        own_c = int(math.floor(x + 0.5))
        for r in range(own_r - reach - 1, own_r + reach + 1):
            for c in range(own_c - reach - 1, own_c + reach + 1):
                # The square (r..r+1, c..c+1), else its lower and left edges if corridors.
                for kind in range(3):
                    if kind == 0:
                        if not _full_at(full, r, c):
                            continue
                        x1, y1 = float(c + 1), float(r + 1)
                    elif kind == 1:
                        if not (_full_at(free, r, c) and _full_at(free, r, c + 1)):
                            continue
                        x1, y1 = float(c + 1), float(r)
                    else:
                        if not (_full_at(free, r, c) and _full_at(free, r + 1, c)):
                            continue
                        x1, y1 = float(c), float(r + 1)
                    px = min(max(x, float(c)), x1)
                    py = min(max(y, float(r)), y1)
                    d = math.sqrt((px - x) ** 2 + (py - y) ** 2)
                    if d < dist[i]:
                        dist[i], ox[i], oy[i] = d, px, py
    return ox, oy, dist


@numba.njit(cache=True)
def _first_visible(
    full: np.ndarray,
    free: np.ndarray,
    qx: np.ndarray,
    qy: np.ndarray,
    guide: np.ndarray,
    ax: np.ndarray,
    ay: np.ndarray,
    ad: np.ndarray,
    rel: float,
    absolute: float,
    tol: float,
) -> np.ndarray:
    """(N,) ``min |q - a| + D(a)`` over anchors visible from q, taken as the first visible one
    in ascending key order among keys within the guide band; NaN where none is (lattice units)."""
    n = len(qx)
    out = np.full(n, np.nan)
    keys = np.empty(len(ax))
    idx = np.empty(len(ax), dtype=np.int64)
    for i in range(n):
        g = guide[i]
        if not math.isfinite(g):
            continue
        lo = g * (1.0 - rel) - absolute
        hi = g * (1.0 + rel) + absolute
        m = 0
        for a in range(len(ax)):
            # lo <= |q - a| + D(a) <= hi, compared on squares first (no square root per anchor).
            reach = hi - ad[a]
            if reach < 0.0:
                continue
            ex = ax[a] - qx[i]
            ey = ay[a] - qy[i]
            d2 = ex * ex + ey * ey
            if d2 > reach * reach:
                continue
            k = math.sqrt(d2) + ad[a]
            if k >= lo:
                keys[m] = k
                idx[m] = a
                m += 1
        if m == 0:
            continue
        order = np.argsort(keys[:m])
        for o in order:
            a = idx[o]
            if _visible(full, free, qx[i], qy[i], ax[a], ay[a], tol):
                out[i] = keys[o]
                break
    return out


@numba.njit(cache=True)
def _dijkstra_dense(d0: np.ndarray, vis: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Shortest distances over a dense visibility graph from per-node start values ``d0``."""
    k = len(d0)
    dist = d0.copy()
    done = np.zeros(k, dtype=np.bool_)
    for _ in range(k):
        best, u = math.inf, -1
        for v in range(k):
            if not done[v] and dist[v] < best:
                best, u = dist[v], v
        if u < 0:
            break
        done[u] = True
        for v in range(k):
            if not done[v] and vis[u, v]:
                cand = best + math.sqrt((xs[u] - xs[v]) ** 2 + (ys[u] - ys[v]) ** 2)
                if cand < dist[v]:
                    dist[v] = cand
    return dist


class GridGeometry:
    """The free-cell polygon of one grid: full dual squares, reflex corners, corner visibility.

    Independent of the goal set, so :func:`grid_geometry` builds it once per grid content and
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
        self.corner_vis = _visibility_matrix(
            self.full, self.free, self.corner_x, self.corner_y, VISIBILITY_TOLERANCE_CELLS
        )


_GEOMETRY: OrderedDict[str, GridGeometry] = OrderedDict()


def grid_geometry(grid: NavigableGrid) -> GridGeometry:
    """The (cached) :class:`GridGeometry` of ``grid``."""
    key = grid_fingerprint(grid)
    geo = _GEOMETRY.get(key)
    if geo is None:
        geo = _GEOMETRY[key] = GridGeometry(grid)
        if len(_GEOMETRY) > GEOMETRY_CACHE_SIZE:
            _GEOMETRY.popitem(last=False)
    else:
        _GEOMETRY.move_to_end(key)
    return geo


class DistanceField:
    """Geodesic distance from any point of the free-cell polygon to the nearest goal point.

    ``values[i, j]`` is the fast-marching field at the cell centres (metres; ``inf`` for
    blocked or unreachable cells): the guide of :meth:`lookup`, and what ``reachable`` reads.
    :meth:`lookup` itself is exact on the free-cell polygon (module docstring). Goal points
    outside free space still seed the field where their seed circle reaches free cells, and
    are moved onto the polygon (plus that step) when it is within ``SNAP_NEIGHBOURHOOD_CELLS``;
    goal points farther from free space are ignored.
    """

    def __init__(self, grid: NavigableGrid, goal_points: np.ndarray) -> None:
        self.grid = grid
        self.goal_points = _as_points(goal_points)
        self.values = self._march()
        self._goal_tree = cKDTree(self.goal_points) if len(self.goal_points) else None
        self.geometry = grid_geometry(grid)
        self._anchor_x, self._anchor_y, self._anchor_d = self._anchors()

    # -- exact anchors -------------------------------------------------------------------
    def _lattice(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World (N, 2) -> lattice x (continuous column), y (continuous row)."""
        cell = self.grid.cell_size
        return (
            (p[:, 0] - self.grid.origin[0]) / cell - 0.5,
            (p[:, 1] - self.grid.origin[1]) / cell - 0.5,
        )

    def _world(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        cell = self.grid.cell_size
        return np.stack(
            [self.grid.origin[0] + (x + 0.5) * cell, self.grid.origin[1] + (y + 0.5) * cell], axis=1
        )

    def _anchors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lattice x, y and exact distance (cells) of every goal point and reachable corner."""
        geo = self.geometry
        empty = np.zeros(0, dtype=np.float64)
        if len(self.goal_points) == 0:
            return empty, empty, empty
        goals = self.goal_points[np.isfinite(self.goal_points).all(axis=1)]
        if len(goals) == 0:
            return empty, empty, empty
        gx, gy = self._lattice(np.unique(goals, axis=0))
        gx, gy, gd = _snap_into(
            geo.full, geo.free, gx, gy, SNAP_NEIGHBOURHOOD_CELLS, VISIBILITY_TOLERANCE_CELLS
        )
        keep = np.isfinite(gd)
        gx, gy, gd = gx[keep], gy[keep], gd[keep]
        if len(geo.corner_x) == 0:
            return gx, gy, gd
        rows, cols = geo.corner_cells.T
        guide = self.values[rows, cols] / self.grid.cell_size
        d0 = _first_visible(
            geo.full, geo.free, geo.corner_x, geo.corner_y, guide, gx, gy, gd,
            GUIDE_REL_MARGIN, GUIDE_ABS_MARGIN_CELLS, VISIBILITY_TOLERANCE_CELLS,
        )  # fmt: skip
        d0 = np.where(np.isnan(d0), np.inf, d0)  # no goal in sight: reached through corners
        dc = _dijkstra_dense(d0, geo.corner_vis, geo.corner_x, geo.corner_y)
        fin = np.isfinite(dc)
        return (
            np.concatenate([gx, geo.corner_x[fin]]),
            np.concatenate([gy, geo.corner_y[fin]]),
            np.concatenate([gd, dc[fin]]),
        )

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

        Exact on the free-cell polygon: the first visible anchor (goal point or corner) in
        ascending ``|q - a| + D(a)``, among those within the band around the fmm guide. A
        point off the polygon (in the outer half of a boundary cell, or in a blocked cell
        grazing the margin) first steps to the nearest polygon point within
        ``SNAP_NEIGHBOURHOOD_CELLS`` and adds that step. Points the exact step cannot place
        keep the fmm value (:meth:`fmm_lookup`); unreachable points are ``inf``.
        """
        p = _as_points(points)
        n = len(p)
        out = np.full(n, np.inf, dtype=np.float64)
        if n == 0:
            return out
        done = np.zeros(n, dtype=bool)
        h, w = self.grid.shape
        finite = np.isfinite(p).all(axis=1)
        x, y = self._lattice(np.where(finite[:, None], p, 0.0))
        near = finite & (x > -1.0) & (x < w) & (y > -1.0) & (y < h)
        idx = np.nonzero(near)[0]
        if len(idx) and len(self._anchor_x):
            geo = self.geometry
            sx, sy, step = _snap_into(
                geo.full, geo.free, x[idx], y[idx], SNAP_NEIGHBOURHOOD_CELLS, VISIBILITY_TOLERANCE_CELLS
            )
            ok = np.isfinite(step)
            idx, sx, sy, step = idx[ok], sx[ok], sy[ok], step[ok]
            guide = self.fmm_lookup(self._world(sx, sy)) / self.grid.cell_size
            exact = _first_visible(
                geo.full, geo.free, sx, sy, guide, self._anchor_x, self._anchor_y, self._anchor_d,
                GUIDE_REL_MARGIN, GUIDE_ABS_MARGIN_CELLS, VISIBILITY_TOLERANCE_CELLS,
            )  # fmt: skip
            got = np.isfinite(exact)
            out[idx[got]] = (exact[got] + step[got]) * self.grid.cell_size
            done[idx[got]] = True
        if not done.all():
            out[~done] = self.fmm_lookup(p[~done])
        return out

    def fmm_lookup(self, points: np.ndarray) -> np.ndarray:
        """(N,) the fast-marching field read at continuous points (the guide of :meth:`lookup`).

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
