"""Exact Euclidean shortest paths among polygonal obstacles: the yardstick for geodesic.py.

Not used at run time. Tests and ``benchmarks/bench_geodesic.py`` measure the fast-marching
fields of :mod:`compassnav.sim.geodesic` against it.

Why a visibility graph: in a polygonal free region the shortest path between two points
is a polyline that bends only at reflex vertices of the region (convex corners of the
obstacles). Connecting mutually visible reflex vertices and running Dijkstra on that
graph gives the exact length, up to floating point, with no grid or direction bias.
Visibility is tested with shapely's ``covers`` on a region grown by a tiny tolerance so
a path that grazes a corner or runs along a wall still counts as inside.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.ops import unary_union

from compassnav.sim.navgrid import NavigableGrid

VISIBILITY_TOLERANCE_M = 1e-7
"""Growth of the region for visibility tests, metres: far below any cell (5 cm) but above the
rounding error of segment/boundary intersection, so corner-grazing paths stay visible."""

_REFLEX_EPS = 1e-12  # cross products below this are collinear vertices, not corners


def free_region_from_grid(grid: NavigableGrid) -> Polygon | MultiPolygon:
    """The polygon through the free cell centres of ``grid`` (the domain fmm sees).

    Union of the free cell squares, shrunk by half a cell with mitred corners, so the
    boundary passes through the outermost free cell centres. Corridors one cell wide
    collapse to lines and are dropped: build test grids wider than that.
    """
    cell = grid.cell_size
    squares = _raster_union(np.asarray(grid.free, dtype=bool), grid.origin, cell)
    if squares.is_empty:
        return Polygon()
    return squares.buffer(-cell / 2.0, join_style="mitre")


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

    def __init__(self, region: Polygon | MultiPolygon) -> None:
        self.region = region
        self._vis_region = region.buffer(VISIBILITY_TOLERANCE_M, join_style="mitre")
        shapely.prepare(self._vis_region)
        shapely.prepare(region)
        self.corners = _reflex_vertices(region)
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
        # Distance from start to every corner: first hop to a visible corner, then the graph.
        seen = np.nonzero(vis_s)[0]
        if len(seen) == 0:
            return best
        dc = np.min(ds[seen][:, None] + self.apsp[seen], axis=0)
        for goal in g:
            # A goal farther (straight line) than the best so far cannot improve it.
            if np.hypot(*(goal - s)) >= best:
                continue
            vis_g = self._visible(goal, self.corners)
            if vis_g.any():
                cand = dc[vis_g] + np.hypot(*(self.corners[vis_g] - goal).T)
                best = min(best, float(np.min(cand)))
        return best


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
