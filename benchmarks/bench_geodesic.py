"""Geodesic distance: distance fields vs the exact reference and per-query A*.

Prints, for a 25 m x 25 m floor at 5 cm (500 x 500 cells) with walls, door gaps and furniture:

* field build time (one goal point, and a realistic goal set of ~1,000 view points), and the
  once-per-grid corner visibility graph the exact lookups use,
* vectorised lookups per second: exact (``DistanceField.lookup``) and the fmm field alone
  (``fmm_lookup``, what lookups were before),
* relative error (mean, signed mean = bias, max) of both against the exact visibility-graph
  shortest path (``tests/geodesic_reference.py``) on random start/goal pairs, in the
  free-cell geometry the grid describes (the domain lookups are exact on) and in the
  continuous C-space the grid was rasterised from (adds the grid's own discretisation),
* per-query A*, 8-connected with sqrt(2) diagonals and no corner cutting (numba), queries per
  second and error, pyastar2d too if installed (wrong diagonal costs, speed only), and the
  speed ratio field/A* for one episode's worth of queries,
* the same error measure on generated procedural houses (reference: the C-space of the
  house's obstacle raster, and the free-cell geometry of the navigable grid).

Run: ``.venv/bin/python benchmarks/bench_geodesic.py [--pairs 300] [--houses 3]``.
Pre-project anchors (docs/architecture.md, "Measured"): fmm field ~30 ms, mean error 0.9%,
pyastar2d 451 queries/s.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import box

from compassnav.sim.geodesic import DistanceField, clear_geometry_cache, grid_geometry
from compassnav.sim.navgrid import NavigableGrid

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the exact reference lives with its tests
from geodesic_reference import (  # noqa: E402
    VisibilityGraph,
    astar_8connected,
    free_region_from_grid,
    free_region_from_obstacle_grid,
    free_region_from_obstacles,
)

SIZE_M = 25.0  # the pre-project anchors' 25 m house (docs/architecture.md, "Measured")
CELL_M = 0.05  # 5 cm cells -> 500 x 500
AGENT_RADIUS_M = 0.18  # habitat ObjectNav
ROOM_M = 5.0  # rooms of a 5 x 5 grid
DOOR_M = 1.0  # HouseConfig.door_width
WALL_M = 0.12  # HouseConfig.wall_thickness
GOAL_SET_SIZE = 1000  # a realistic goal set has ~1,000 view points (docs/architecture.md, "Measured")
EPISODE_QUERIES = 2500  # ~2,500 candidate queries per episode (same source)
MIN_PAIR_M = 1.0  # relative error is ill-conditioned on very short pairs
ARC_SEGMENTS = 4  # quarter-circle segments of the grown obstacles (reference polygon)
EXACT_LOOKUPS = 20_000  # exact lookups timed (each is a few visibility walks, ~10 us)
FMM_LOOKUPS = 1_000_000  # fmm-only lookups timed (bilinear reads, ~1 us)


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


def pyastar2d_length(weights: np.ndarray, grid: NavigableGrid, s: np.ndarray, g: np.ndarray) -> float:
    import pyastar2d

    (si, sj), (gi, gj) = grid.world_to_cell(np.stack([s, g]))
    path = pyastar2d.astar_path(
        weights, (int(si), int(sj)), (int(gi), int(gj)), allow_diagonal=True
    )
    if path is None:
        return float("inf")
    # Generous to pyastar2d: measure its polyline, not its (wrong, diagonal = 1) internal cost.
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T)) * grid.cell_size)


def rel_errors(approx, exact):
    """Signed relative errors on pairs at least MIN_PAIR_M apart."""
    a, e = np.asarray(approx), np.asarray(exact)
    ok = np.isfinite(e) & (e >= MIN_PAIR_M)
    return (a[ok] - e[ok]) / e[ok]


def fmt(err: np.ndarray) -> str:
    return (
        f"mean {np.abs(err).mean():.3%}  signed {err.mean():+.3%}  max {np.abs(err).max():.3%}"
        f" ({len(err)} pairs)"
    )


def bench_synthetic(n_pairs: int, rng) -> None:
    region, grid = synthetic_world(rng)
    t = time.perf_counter()
    graph = VisibilityGraph(region)
    cells = VisibilityGraph(free_region_from_grid(grid))
    tiny = NavigableGrid(free=np.ones((8, 8), dtype=bool), origin=(0.0, 0.0), cell_size=CELL_M)
    DistanceField(tiny, tiny.free_points()[:1]).lookup(tiny.free_points())  # numba compile
    clear_geometry_cache()
    t_geo = time.perf_counter()
    grid_geometry(grid)
    t_geo = time.perf_counter() - t_geo
    print(
        f"grid {grid.shape[0]}x{grid.shape[1]} @ {CELL_M * 100:.0f} cm, free {grid.free.mean():.0%}; "
        f"reference graphs {len(graph.corners)} / {len(cells.corners)} corners "
        f"({time.perf_counter() - t:.1f} s); load average {os.getloadavg()[0]:.2f}"
    )
    pairs = sample_pairs(rng, grid, graph, n_pairs)
    pairs = pairs[cells.contains(pairs[:, 0]) & cells.contains(pairs[:, 1])]

    build, new, old, exact, exact_cells = [], [], [], [], []
    for s, g in pairs:
        t = time.perf_counter()
        field = DistanceField(grid, g[None])
        build.append(time.perf_counter() - t)
        new.append(field.lookup(s[None])[0])
        old.append(field.fmm_lookup(s[None])[0])
        exact.append(graph.distance(s, g[None]))
        exact_cells.append(cells.distance(s, g[None]))

    fp = grid.free_points()
    goals = fp[rng.integers(len(fp), size=GOAL_SET_SIZE)]
    t = time.perf_counter()
    big = DistanceField(grid, goals)
    t_big = time.perf_counter() - t
    q = fp[rng.integers(len(fp), size=FMM_LOOKUPS)] + rng.uniform(
        -CELL_M / 2, CELL_M / 2, (FMM_LOOKUPS, 2)
    )
    big.lookup(q[:1000])
    t = time.perf_counter()
    big.fmm_lookup(q)
    lps_fmm = len(q) / (time.perf_counter() - t)
    t = time.perf_counter()
    big.lookup(q[:EXACT_LOOKUPS])
    lps = EXACT_LOOKUPS / (time.perf_counter() - t)
    t = time.perf_counter()
    big.lookup(q[EXACT_LOOKUPS : EXACT_LOOKUPS + EPISODE_QUERIES])
    t_episode = t_big + time.perf_counter() - t

    n_astar = min(len(pairs), 200)
    astar_8connected(grid, pairs[0, 0], pairs[0, 1])  # compile outside the timing
    t = time.perf_counter()
    astar = [astar_8connected(grid, s, g) for s, g in pairs[:n_astar]]
    qps = n_astar / (time.perf_counter() - t)

    print(f"field, 1 goal point:            {np.median(build) * 1e3:7.1f} ms (median of {len(build)})")
    print(f"field, {GOAL_SET_SIZE} goal points:        {t_big * 1e3:7.1f} ms")
    print(f"corner visibility graph (once per grid): {t_geo * 1e3:7.1f} ms")
    print(f"lookups: exact {lps:9.3g} /s, fmm only {lps_fmm:9.3g} /s")
    print("vs the exact path in the free-cell geometry (what lookups are exact on):")
    print(f"  exact lookups:   {fmt(rel_errors(new, exact_cells))}")
    print(f"  fmm only (before): {fmt(rel_errors(old, exact_cells))}")
    print("vs the exact path in the continuous C-space (adds the grid's discretisation):")
    print(f"  exact lookups:   {fmt(rel_errors(new, exact))}")
    print(f"  fmm only (before): {fmt(rel_errors(old, exact))}")
    print(
        f"A* 8-connected, correct costs, {n_astar} queries: {qps:7.0f} queries/s, "
        f"vs free cells {fmt(rel_errors(astar, exact_cells[:n_astar]))}"
    )
    try:
        weights = np.where(grid.free, 1.0, np.inf).astype(np.float32)
        t = time.perf_counter()
        py = [pyastar2d_length(weights, grid, s, g) for s, g in pairs[:n_astar]]
        qps_py = n_astar / (time.perf_counter() - t)
        print(
            f"pyastar2d, {n_astar} queries: {qps_py:7.0f} queries/s, "
            f"vs free cells {fmt(rel_errors(py, exact_cells[:n_astar]))}"
        )
    except ImportError:
        print("pyastar2d not installed (pip install pyastar2d): skipped")
    t_astar_episode = EPISODE_QUERIES / qps
    print(
        f"one episode ({EPISODE_QUERIES} queries): field {t_episode * 1e3:.0f} ms vs A* {t_astar_episode:.1f} s "
        f"-> field {t_astar_episode / t_episode:.0f}x faster"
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
            "free cells": free_region_from_grid(grid),
        }
        fp = grid.free_points()
        pairs = fp[rng.integers(len(fp), size=(n_pairs, 2))]
        fields = [DistanceField(grid, g[None]) for g in pairs[:, 1]]
        new = [f.lookup(s[None])[0] for f, s in zip(fields, pairs[:, 0], strict=True)]
        old = [f.fmm_lookup(s[None])[0] for f, s in zip(fields, pairs[:, 0], strict=True)]
        print(f"house {seed}: {grid.shape[0]}x{grid.shape[1]}")
        for name, region in refs.items():
            graph = VisibilityGraph(region)
            exact = [graph.distance(s, g[None]) for s, g in pairs]
            print(f"  vs {name:16s} exact lookups {fmt(rel_errors(new, exact))} | fmm only {fmt(rel_errors(old, exact))}")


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
