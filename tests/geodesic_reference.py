"""Exact Euclidean shortest paths among polygonal obstacles: the yardstick for sim/geodesic/.

Not used at run time, so it lives with its users, not in the package (and shapely is a dev
dependency only): tests import it as ``geodesic_reference`` (pytest puts tests/ on the path),
``benchmarks/bench_geodesic.py`` / ``bench_oracle.py`` put tests/ on ``sys.path`` first. Both
measure the distance fields of :mod:`compassnav.sim.geodesic` against it. The module also
holds the per-query grid A* baseline those benchmarks time (8-connected, correct diagonal
costs, no corner cutting), which is *not* exact.

Why a visibility graph: in a polygonal free region the shortest path between two points
is a polyline that bends only at reflex vertices of the region (convex corners of the
obstacles). Connecting mutually visible reflex vertices and running Dijkstra on that
graph gives the exact length, up to floating point, with no grid or direction bias.
Visibility is tested with shapely's ``covers`` on a region grown by a tiny tolerance so
a path that grazes a corner or runs along a wall still counts as inside.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np
import shapely
from scipy.ndimage import distance_transform_edt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.ops import unary_union

from compassnav.sim.navgrid import NavigableGrid

VISIBILITY_TOLERANCE_M = 1e-7
"""Growth of the region for visibility tests, metres: far below any cell (5 cm) but above the
rounding error of segment/boundary intersection, so corner-grazing paths stay visible."""

_GOAL_CHUNK = 256  # goals per vectorised corner-goal visibility call (bounds memory)

_REFLEX_EPS = 1e-12  # cross products below this are collinear vertices, not corners


def free_region_from_grid(grid: NavigableGrid, corridors: bool = True):
    """The free-cell geometry of ``grid`` (the domain fmm sees and geodesic lookups are exact on).

    Union of the free cell squares, shrunk by half a cell with mitred corners, so the
    boundary passes through the outermost free cell centres (the union of the squares spanned
    by 2x2 blocks of free centres). Corridors one cell wide collapse under that shrink, yet
    fmm marches along them and the agent fits through them: with ``corridors`` the segments
    joining 4-adjacent free centres that the polygon does not cover are added back as lines
    (the result is then a GeometryCollection). Generated houses have a few dozen of them, and
    one can be a shortcut several cells shorter than the way round.
    """
    cell = grid.cell_size
    free = np.asarray(grid.free, dtype=bool)
    squares = _raster_union(free, grid.origin, cell)
    if squares.is_empty:
        return Polygon()
    region = squares.buffer(-cell / 2.0, join_style="mitre")
    if not corridors:
        return region
    # An edge between 4-adjacent free centres is in the shrunk polygon iff one of the two 2x2
    # blocks of cells beside it is all free; the others are the one-cell-wide corridors.
    block = np.pad(free[:-1, :-1] & free[1:, :-1] & free[:-1, 1:] & free[1:, 1:], 1)
    horiz = free[:, :-1] & free[:, 1:] & ~(block[:-1, 1:-1] | block[1:, 1:-1])
    vert = free[:-1] & free[1:] & ~(block[1:-1, :-1] | block[1:-1, 1:])
    a = np.concatenate([np.argwhere(horiz), np.argwhere(vert)])
    b = np.concatenate([np.argwhere(horiz) + (0, 1), np.argwhere(vert) + (1, 0)])
    if len(a) == 0:
        return region
    loose = shapely.linestrings(np.stack([grid.cell_to_world(a), grid.cell_to_world(b)], axis=1))
    return shapely.GeometryCollection([*_parts(region), *loose])


def _parts(region) -> list:
    """The polygons and lines of a region, flattened."""
    if region.is_empty:
        return []
    if hasattr(region, "geoms"):
        return [p for g in region.geoms for p in _parts(g)]
    return [region]


def _raster_union(mask: np.ndarray, origin: tuple[float, float], cell: float):
    """Union of the squares of the True cells of ``mask`` (row runs merged first)."""
    ox, oy = origin
    boxes = []
    for i in range(mask.shape[0]):
        row = np.concatenate([[False], mask[i], [False]]).astype(np.int8)
        d = np.diff(row)
        starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
        for s, e in zip(starts, ends, strict=True):
            boxes.append(box(ox + s * cell, oy + i * cell, ox + e * cell, oy + (i + 1) * cell))
    return unary_union(boxes) if boxes else Polygon()


def free_region_from_obstacle_grid(
    obstacles: np.ndarray,
    origin: tuple[float, float],
    cell: float,
    radius: float,
    quad_segs: int = 4,
) -> Polygon | MultiPolygon:
    """C-space of a disc agent among rasterised obstacles (e.g. ``House.obstacles``).

    The obstacle cells' squares, grown by ``radius`` with round joins (``quad_segs`` segments
    per quarter circle), are removed from the grid's extent. This is the geometry a
    navigable grid eroded by ``radius`` approximates, so it measures the grid's fmm error.
    """
    h, w = obstacles.shape
    extent = box(origin[0], origin[1], origin[0] + w * cell, origin[1] + h * cell)
    grown = _raster_union(np.asarray(obstacles, dtype=bool), origin, cell).buffer(
        radius, quad_segs=quad_segs
    )
    return extent.difference(grown)


def free_region_from_obstacles(
    bounds: tuple[float, float, float, float],
    obstacles: list,
    radius: float,
    quad_segs: int = 4,
    join_style: str = "round",
) -> Polygon | MultiPolygon:
    """Configuration space of a disc agent: ``bounds`` shrunk, minus obstacles grown, by ``radius``.

    ``obstacles`` are shapely geometries (walls, furniture footprints). Round joins give the
    exact C-space up to the arc polygonisation (``quad_segs`` per quarter circle); ``"mitre"``
    grows boxes into boxes, which keeps the reference graph small for large benchmarks.
    """
    outer = box(*bounds).buffer(-radius, join_style="mitre")
    if not obstacles:
        return outer
    return outer.difference(
        unary_union(obstacles).buffer(radius, quad_segs=quad_segs, join_style=join_style)
    )


def _bend_vertices(region) -> np.ndarray:
    """Every point where a shortest path through ``region`` can bend: the reflex vertices of
    its polygons, the points where polygons (or a ring) touch themselves, and the vertices of
    its lines. Extra vertices would only cost time; a missing one makes paths too long."""
    parts = _parts(region)
    polys = [p for p in parts if isinstance(p, Polygon)]
    lines = [p for p in parts if not isinstance(p, Polygon)]
    out = [_reflex_vertices(MultiPolygon(polys))] if polys else []
    ring_vertices = [
        np.asarray(ring.coords)[:-1] for p in polys for ring in [p.exterior, *p.interiors]
    ]
    if ring_vertices:
        allv = np.round(np.concatenate(ring_vertices), 9)
        uniq, counts = np.unique(allv, axis=0, return_counts=True)
        out.append(uniq[counts > 1])  # pinch points
    out += [np.asarray(line.coords) for line in lines]
    if not out:
        return np.zeros((0, 2))
    return np.unique(np.round(np.concatenate(out), 9), axis=0)


def _reflex_vertices(region: Polygon | MultiPolygon) -> np.ndarray:
    polys = list(region.geoms) if isinstance(region, MultiPolygon) else [region]
    out = []
    for poly in polys:
        if poly.is_empty:
            continue
        poly = shapely.geometry.polygon.orient(poly, sign=1.0)  # free space left of every ring
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)[:-1]
            if len(c) < 3:
                continue
            prev, nxt = np.roll(c, 1, axis=0), np.roll(c, -1, axis=0)
            a, b = c - prev, nxt - c
            cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
            out.append(c[cross < -_REFLEX_EPS])
    return np.concatenate(out) if out else np.zeros((0, 2))


class VisibilityGraph:
    """Reflex vertices of a free region with all-pairs shortest paths between them.

    Built once per region (O(V^2) visibility tests); each query then costs O(V) tests per
    query point.
    """

    def __init__(self, region) -> None:
        self.region = region
        self._vis_region = region.buffer(VISIBILITY_TOLERANCE_M, join_style="mitre")
        shapely.prepare(self._vis_region)
        shapely.prepare(region)
        self._goal_key: bytes | None = None
        self._goal_cost = np.zeros(0)
        self.corners = _bend_vertices(region)
        v = len(self.corners)
        if v:
            ii, jj = np.triu_indices(v, k=1)
            seg = np.stack([self.corners[ii], self.corners[jj]], axis=1)
            vis = shapely.covers(self._vis_region, shapely.linestrings(seg))
            ii, jj = ii[vis], jj[vis]
            w = np.hypot(*(self.corners[ii] - self.corners[jj]).T)
            # Zero-length edges vanish in sparse matrices; corners are distinct, so w > 0.
            adj = csr_matrix(
                (np.concatenate([w, w]), (np.concatenate([ii, jj]), np.concatenate([jj, ii]))),
                shape=(v, v),
            )
            self.apsp = shortest_path(adj, method="D", directed=False)
        else:
            self.apsp = np.zeros((0, 0))

    def _visible(self, point: np.ndarray, targets: np.ndarray) -> np.ndarray:
        if len(targets) == 0:
            return np.zeros(0, dtype=bool)
        seg = np.stack([np.broadcast_to(point, targets.shape), targets], axis=1)
        return shapely.covers(self._vis_region, shapely.linestrings(seg))

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return shapely.covers(self._vis_region, shapely.points(p))

    def distance(self, start: np.ndarray, goals: np.ndarray) -> float:
        """Exact shortest-path length from ``start`` to the nearest of ``goals`` (inf if none)."""
        s = np.asarray(start, dtype=np.float64).reshape(2)
        g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        if len(g) == 0 or not self.contains(s)[0]:
            return float("inf")
        g = g[self.contains(g)]
        if len(g) == 0:
            return float("inf")
        best = np.inf
        direct = self._visible(s, g)
        if direct.any():
            best = float(np.min(np.hypot(*(g[direct] - s).T)))
        if len(self.corners) == 0:
            return best
        ds = np.full(len(self.corners), np.inf)
        vis_s = self._visible(s, self.corners)
        ds[vis_s] = np.hypot(*(self.corners[vis_s] - s).T)
        # First hop to a visible corner, then the corner's shortest way on to a goal.
        seen = np.nonzero(vis_s)[0]
        if len(seen) == 0:
            return best
        return min(best, float(np.min(ds[seen] + self._corner_to_goals(g)[seen])))

    def _corner_to_goals(self, goals: np.ndarray) -> np.ndarray:
        """(V,) shortest path from each corner to the nearest of ``goals`` (its last leg straight
        from a corner that sees the goal); cached for the last goal set, which many queries share."""
        key = goals.tobytes()
        if self._goal_key == key:
            return self._goal_cost
        v = len(self.corners)
        last = np.full(v, np.inf)  # straight line from each corner to the nearest goal it sees
        for start in range(0, len(goals), _GOAL_CHUNK):
            chunk = goals[start : start + _GOAL_CHUNK]
            a = np.repeat(self.corners, len(chunk), axis=0)
            b = np.tile(chunk, (v, 1))
            vis = shapely.covers(self._vis_region, shapely.linestrings(np.stack([a, b], axis=1)))
            d = np.where(vis, np.hypot(*(a - b).T), np.inf).reshape(v, len(chunk))
            np.minimum(last, d.min(axis=1), out=last)
        self._goal_key, self._goal_cost = key, np.min(self.apsp + last[None, :], axis=1)
        return self._goal_cost


def exact_geodesic(
    region: NavigableGrid | Polygon | MultiPolygon | VisibilityGraph,
    start: np.ndarray,
    goals: np.ndarray,
) -> float:
    """Exact Euclidean shortest path from ``start`` to the nearest goal, metres (inf if unreachable).

    ``region`` is the free space as a shapely polygon (e.g. from
    :func:`free_region_from_obstacles`), a :class:`NavigableGrid` (its cell-centre polygon,
    :func:`free_region_from_grid`) or a prebuilt :class:`VisibilityGraph` to reuse across
    many queries.
    """
    if isinstance(region, NavigableGrid):
        region = free_region_from_grid(region)
    graph = region if isinstance(region, VisibilityGraph) else VisibilityGraph(region)
    return graph.distance(start, goals)


# -- per-query grid A* (the paper's planner; a benchmark baseline, not exact) -----------------

_OCTILE_STEPS = np.array(
    [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64
)
"""The eight grid moves (row, col); a diagonal costs sqrt(2) cells."""


@numba.njit(cache=True)
def _astar(free, sr, sc, goal_mask, gr, gc, hgrid, steps):
    """A* on the 8-connected free grid, diagonals sqrt(2), no corner cutting (a diagonal move
    needs both side cells free). Single goal (gr, gc >= 0, octile heuristic) or the nearest
    cell of ``goal_mask`` (gr < 0, heuristic ``hgrid``). Path cost in cells, inf if none."""
    h, w = free.shape
    if not free[sr, sc]:
        return math.inf, 0
    root2 = math.sqrt(2.0)
    gcost = np.full((h, w), math.inf)
    closed = np.zeros((h, w), dtype=np.bool_)
    gcost[sr, sc] = 0.0
    heap = [(0.0, sr * w + sc)]
    expanded = 0
    while heap:
        _, node = heapq.heappop(heap)
        r, c = node // w, node % w
        if closed[r, c]:
            continue
        closed[r, c] = True
        expanded += 1
        if (gr >= 0 and r == gr and c == gc) or (gr < 0 and goal_mask[r, c]):
            return gcost[r, c], expanded
        for k in range(8):
            dr, dc = steps[k, 0], steps[k, 1]
            nr, nc = r + dr, c + dc
            if nr < 0 or nr >= h or nc < 0 or nc >= w or not free[nr, nc] or closed[nr, nc]:
                continue
            if dr != 0 and dc != 0:
                if not (free[r + dr, c] and free[r, c + dc]):
                    continue  # no corner cutting
                ng = gcost[r, c] + root2
            else:
                ng = gcost[r, c] + 1.0
            if ng < gcost[nr, nc]:
                gcost[nr, nc] = ng
                if gr >= 0:
                    ar, ac = abs(nr - gr), abs(nc - gc)
                    hh = max(ar, ac) + (root2 - 1.0) * min(ar, ac)
                else:
                    hh = hgrid[nr, nc]
                heapq.heappush(heap, (ng + hh, nr * w + nc))
    return math.inf, expanded


def astar_8connected(grid: NavigableGrid, start: np.ndarray, goal: np.ndarray) -> float:
    """Metres of the 8-connected grid path (diagonal sqrt(2), no corner cutting) from the cell of
    ``start`` to the cell of ``goal``: the per-query planner the paper runs per candidate. Its
    step directions make it ~5% long (``benchmarks/bench_oracle.py``); it is a speed and error baseline."""
    (sr, sc), (gr, gc) = grid.world_to_cell(np.stack([np.ravel(start), np.ravel(goal)]))
    h, w = grid.shape
    if not (0 <= sr < h and 0 <= sc < w and 0 <= gr < h and 0 <= gc < w) or not grid.free[gr, gc]:
        return math.inf
    free = np.ascontiguousarray(grid.free, dtype=np.bool_)
    dummy = np.zeros((1, 1), dtype=np.bool_)
    cost, _ = _astar(free, sr, sc, dummy, gr, gc, np.zeros((1, 1)), _OCTILE_STEPS)
    return cost * grid.cell_size


class NearestGoalAStar:
    """Per-query A* to the *nearest* of a goal set in one search: goal cells as a mask, and the
    Euclidean distance to the nearest goal cell (an exact distance transform, admissible and
    consistent for sqrt(2) diagonals) as the heuristic. Same paths as one single-goal search
    per goal point with the minimum kept, without the repeated searches."""

    def __init__(self, grid: NavigableGrid, goals: np.ndarray) -> None:
        self.grid = grid
        self.free = np.ascontiguousarray(grid.free, dtype=np.bool_)
        h, w = grid.shape
        cells = grid.world_to_cell(np.asarray(goals, dtype=np.float64).reshape(-1, 2))
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        cells = cells[ok]
        self.goal_mask = np.zeros((h, w), dtype=np.bool_)
        self.goal_mask[cells[:, 0], cells[:, 1]] = True
        self.goal_mask &= self.free
        self.heuristic = (
            distance_transform_edt(~self.goal_mask) if self.goal_mask.any() else np.zeros((h, w))
        )
        self.expanded = 0

    def distance(self, point: np.ndarray) -> float:
        (r, c), = self.grid.world_to_cell(np.ravel(point))
        h, w = self.grid.shape
        if not (0 <= r < h and 0 <= c < w) or not self.goal_mask.any():
            return math.inf
        cost, n = _astar(self.free, r, c, self.goal_mask, -1, -1, self.heuristic, _OCTILE_STEPS)
        self.expanded += n
        return cost * self.grid.cell_size
