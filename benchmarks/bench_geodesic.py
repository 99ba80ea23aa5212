"""Geodesic distance: fast-marching fields vs the exact reference and per-query A*.

Prints, for a 25 m x 25 m floor at 5 cm (500 x 500 cells) with walls, door gaps and furniture:

* field build time (one goal point, and a realistic goal set of ~1,000 view points),
* vectorised lookups per second,
* mean / max relative error against the exact visibility-graph shortest path
  (:mod:`compassnav.sim.geodesic_reference`) on random start/goal pairs,
* per-query A* (pyastar2d, a benchmark-only dependency: ``pip install pyastar2d``) queries per
  second and error, and the speed ratio fields/A* for one episode's worth of queries,
* the same error measure on generated procedural houses (reference: the C-space of the
  house's obstacle raster, and the polygon through the navigable grid's cell centres).

Run: ``.venv/bin/python benchmarks/bench_geodesic.py [--pairs 300] [--houses 3]``.
FACTS.md anchors: fmm field ~30 ms, mean error 0.9%, pyastar2d 451 queries/s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import shapely
from shapely.geometry import box

from compassnav.sim.geodesic import DistanceField
from compassnav.sim.geodesic_reference import (
    VisibilityGraph,
    free_region_from_grid,
    free_region_from_obstacle_grid,
    free_region_from_obstacles,
)
from compassnav.sim.navgrid import NavigableGrid

SIZE_M = 25.0  # FACTS.md benchmark: 25 m house
CELL_M = 0.05  # 5 cm cells -> 500 x 500
AGENT_RADIUS_M = 0.18  # habitat ObjectNav
ROOM_M = 5.0  # rooms of a 5 x 5 grid
DOOR_M = 1.0  # HouseConfig.door_width
WALL_M = 0.12  # HouseConfig.wall_thickness
GOAL_SET_SIZE = 1000  # FACTS.md: a realistic goal set has ~1,000 view points
EPISODE_QUERIES = 2500  # FACTS.md: ~2,500 candidate queries per episode
MIN_PAIR_M = 1.0  # relative error is ill-conditioned on very short pairs
ARC_SEGMENTS = 4  # quarter-circle segments of the grown obstacles (reference polygon)


def synthetic_world(rng: np.random.Generator):
    """Walls on a 5 m lattice with one door per wall, plus furniture boxes in every room."""
    obstacles = []
    n = int(SIZE_M / ROOM_M)
    for k in range(1, n):
        c = k * ROOM_M
        for r in range(n):
            lo, hi = r * ROOM_M, (r + 1) * ROOM_M
            door = rng.uniform(lo + 0.5, hi - 0.5 - DOOR_M)
            obstacles += [
                box(c - WALL_M / 2, lo, c + WALL_M / 2, door),
                box(c - WALL_M / 2, door + DOOR_M, c + WALL_M / 2, hi),
            ]
            door = rng.uniform(lo + 0.5, hi - 0.5 - DOOR_M)
            obstacles += [
                box(lo, c - WALL_M / 2, door, c + WALL_M / 2),
                box(door + DOOR_M, c - WALL_M / 2, hi, c + WALL_M / 2),
            ]
    for i in range(n):
        for j in range(n):
            for _ in range(2):
                w, h = rng.uniform(0.4, 1.6, 2)
                x = rng.uniform(i * ROOM_M + 1.0, (i + 1) * ROOM_M - 1.0 - w)
                y = rng.uniform(j * ROOM_M + 1.0, (j + 1) * ROOM_M - 1.0 - h)
                obstacles.append(box(x, y, x + w, y + h))
    # Mitred growth keeps the reference graph at a few hundred corners on this large floor; the
    # grid is rasterised from the same polygon, so the measurement stays consistent.
    region = free_region_from_obstacles(
        (0.0, 0.0, SIZE_M, SIZE_M), obstacles, AGENT_RADIUS_M, join_style="mitre"
    )
    region = region.simplify(0)  # drop collinear vertices
    cells = int(round(SIZE_M / CELL_M))
    xs = (np.arange(cells) + 0.5) * CELL_M
    xx, yy = np.meshgrid(xs, xs)
    grid = NavigableGrid(
        free=shapely.contains_xy(region, xx, yy), origin=(0.0, 0.0), cell_size=CELL_M
    )
    return region, grid


def sample_pairs(rng, grid: NavigableGrid, graph: VisibilityGraph, n: int):
    fp = grid.free_points()
    pts = fp[rng.integers(len(fp), size=(8 * n, 2))]
    ok = graph.contains(pts[:, 0]) & graph.contains(pts[:, 1])
    ok &= np.hypot(*(pts[:, 0] - pts[:, 1]).T) >= MIN_PAIR_M
    return pts[ok][:n]


def astar_length(weights: np.ndarray, grid: NavigableGrid, s: np.ndarray, g: np.ndarray) -> float:
    import pyastar2d

    (si, sj), (gi, gj) = grid.world_to_cell(np.stack([s, g]))
    path = pyastar2d.astar_path(
        weights, (int(si), int(sj)), (int(gi), int(gj)), allow_diagonal=True
    )
    if path is None:
        return float("inf")
    # Generous to A*: measure its polyline, not its (wrong, diagonal = 1) internal cost.
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T)) * grid.cell_size)


def rel_errors(approx, exact):
    a, e = np.asarray(approx), np.asarray(exact)
    ok = np.isfinite(e) & (e >= MIN_PAIR_M)
    return np.abs(a[ok] - e[ok]) / e[ok]


def bench_synthetic(n_pairs: int, rng) -> None:
    region, grid = synthetic_world(rng)
    t = time.perf_counter()
    graph = VisibilityGraph(region)
    print(
        f"grid {grid.shape[0]}x{grid.shape[1]} @ {CELL_M * 100:.0f} cm, free {grid.free.mean():.0%}; "
        f"reference graph {len(graph.corners)} corners ({time.perf_counter() - t:.1f} s)"
    )
    pairs = sample_pairs(rng, grid, graph, n_pairs)

    build, approx, exact = [], [], []
    for s, g in pairs:
        t = time.perf_counter()
        field = DistanceField(grid, g[None])
        build.append(time.perf_counter() - t)
        approx.append(field.lookup(s[None])[0])
        exact.append(graph.distance(s, g[None]))
    err = rel_errors(approx, exact)

    fp = grid.free_points()
    goals = fp[rng.integers(len(fp), size=GOAL_SET_SIZE)]
    t = time.perf_counter()
    big = DistanceField(grid, goals)
    t_big = time.perf_counter() - t
    q = fp[rng.integers(len(fp), size=1_000_000)] + rng.uniform(
        -CELL_M / 2, CELL_M / 2, (1_000_000, 2)
    )
    big.lookup(q[:1000])
    t = time.perf_counter()
    big.lookup(q)
    lps = len(q) / (time.perf_counter() - t)
    t = time.perf_counter()
    big.lookup(q[:EPISODE_QUERIES])
    t_episode = t_big + time.perf_counter() - t

    weights = np.where(grid.free, 1.0, np.inf).astype(np.float32)
    n_astar = min(len(pairs), 200)
    t = time.perf_counter()
    astar = [astar_length(weights, grid, s, g) for s, g in pairs[:n_astar]]
    qps = n_astar / (time.perf_counter() - t)
    err_astar = rel_errors(astar, exact[:n_astar])

    print(
        f"fmm field, 1 goal point:        {np.median(build) * 1e3:7.1f} ms (median of {len(build)})"
    )
    print(f"fmm field, {GOAL_SET_SIZE} goal points:    {t_big * 1e3:7.1f} ms")
    print(f"vectorised lookups:              {lps:9.3g} /s")
    print(f"fmm vs exact, {len(err)} pairs:      mean {err.mean():.2%}  max {err.max():.2%}")
    print(
        f"pyastar2d, {n_astar} queries:         {qps:7.0f} queries/s, mean {err_astar.mean():.2%}  max {err_astar.max():.2%}"
    )
    t_astar_episode = EPISODE_QUERIES / qps
    print(
        f"one episode ({EPISODE_QUERIES} queries): fmm {t_episode * 1e3:.0f} ms vs A* {t_astar_episode:.1f} s "
        f"-> fmm {t_astar_episode / t_episode:.0f}x faster"
    )


def bench_houses(n_houses: int, n_pairs: int, rng) -> None:
    from compassnav.sim.procedural.house import generate_house

    for seed in range(n_houses):
        house = generate_house(seed, build_mesh=False)
        grid = house.navgrid
        refs = {
            "obstacle C-space": free_region_from_obstacle_grid(
                house.obstacles, grid.origin, grid.cell_size, AGENT_RADIUS_M, ARC_SEGMENTS
            ),
            "grid-centre polygon": free_region_from_grid(grid),
        }
        fp = grid.free_points()
        pairs = fp[rng.integers(len(fp), size=(n_pairs, 2))]
        fields = [DistanceField(grid, g[None]) for g in pairs[:, 1]]
        approx = [f.lookup(s[None])[0] for f, s in zip(fields, pairs[:, 0], strict=True)]
        line = f"house {seed}: {grid.shape[0]}x{grid.shape[1]}"
        for name, region in refs.items():
            graph = VisibilityGraph(region)
            exact = [graph.distance(s, g[None]) for s, g in pairs]
            err = rel_errors(approx, exact)
            line += f" | vs {name}: mean {err.mean():.2%} max {err.max():.2%} ({len(err)} pairs)"
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--pairs", type=int, default=300, help="start/goal pairs on the synthetic floor"
    )
    ap.add_argument("--houses", type=int, default=3, help="procedural houses to measure (0 = skip)")
    ap.add_argument("--house-pairs", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    bench_synthetic(args.pairs, rng)
    if args.houses:
        bench_houses(args.houses, args.house_pairs, rng)


if __name__ == "__main__":
    main()
