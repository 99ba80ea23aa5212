"""Oracle annotation: one distance field per episode vs per-candidate A*.

For each val episode the oracle-greedy agent is run and every candidate landing point it
was offered is collected. Then the whole episode's candidates are annotated

* with one fast-marching distance field for the goal set + one vectorised lookup
  (:class:`compassnav.decision.oracle.EpisodeOracle`), and
* with per-candidate A* from pyastar2d (``pip install pyastar2d``, benchmark-only
  baseline), 8-connected on the navigable grid, to the goal view point nearest in a
  straight line (exact multi-goal A* would need one search per view point, so this
  *underestimates* the baseline's cost); path length = Euclidean length of its cells
  (pyastar2d's own cost counts a diagonal as 1, FACTS.md).

Both are scored against the exact shortest path (visibility graph on the grid's free
polygon, :mod:`compassnav.sim.geodesic_reference`) on a random subset of candidates:
mean relative error, and top-1 agreement (same argmin over each decision's candidates).

    .venv/bin/python benchmarks/bench_oracle.py [--episodes 6] [--ref-decisions 25]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from compassnav.decision.greedy import run_oracle_greedy
from compassnav.decision.oracle import EpisodeOracle
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.geodesic_reference import VisibilityGraph, free_region_from_grid
from compassnav.sim.procedural.simulator import ProceduralSimulator
from compassnav.sim.scenes import scene_id


def astar_lengths(grid, points, goals) -> np.ndarray:
    import pyastar2d

    weights = np.where(grid.free, 1.0, np.inf).astype(np.float32)
    out = np.full(len(points), np.inf)
    cells = grid.world_to_cell(points)
    h, w = grid.shape
    for k, (p, (r, c)) in enumerate(zip(points, cells, strict=True)):
        if not (0 <= r < h and 0 <= c < w) or not grid.free[r, c]:
            continue
        g = goals[np.argmin(np.hypot(*(goals - p).T))]
        gr, gc = grid.world_to_cell(g[None])[0]
        path = pyastar2d.astar_path(weights, (int(r), int(c)), (int(gr), int(gc)), allow_diagonal=True)
        if path is None:
            continue
        steps = np.diff(path.astype(np.float64), axis=0)
        out[k] = float(np.hypot(steps[:, 0], steps[:, 1]).sum()) * grid.cell_size
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--ref-decisions", type=int, default=25, help="decisions per episode scored against the exact reference")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    cfg = SimConfig.model_validate({"camera": {"width": args.width, "height": args.width * 3 // 4}})
    sim = ProceduralSimulator(cfg)
    t_field = t_astar = 0.0
    n_queries = n_goals = 0
    err_f: list[float] = []
    err_a: list[float] = []
    top_f = top_a = n_top = 0
    rng = np.random.default_rng(0)
    for i in range(args.episodes):
        sid = scene_id("val", i)
        house = sim.load_house(sid)
        ep = sample_objectnav_episodes(sid, house.navgrid, house.objects, 1, seed=0, config=cfg.episodes)[0]
        decisions = [np.array([c.landing for c in rec.candidates]) for rec in run_oracle_greedy(sim, ep, 60)]
        pts = np.concatenate(decisions)
        goals = ep.goal_view_points
        t0 = time.perf_counter()
        oracle = EpisodeOracle(house.navgrid, goals)  # one field per goal set, built fresh
        d_field = oracle.distance(pts)
        t_field += time.perf_counter() - t0
        t0 = time.perf_counter()
        d_astar = astar_lengths(house.navgrid, pts, goals)
        t_astar += time.perf_counter() - t0
        n_queries += len(pts)
        n_goals += len(goals)
        graph = VisibilityGraph(free_region_from_grid(house.navgrid))
        pick = rng.permutation(len(decisions))[: args.ref_decisions]
        offsets = np.cumsum([0] + [len(d) for d in decisions])
        for j in pick:
            sl = slice(offsets[j], offsets[j + 1])
            ref = np.array([graph.distance(p, goals) for p in pts[sl]])
            ok = np.isfinite(ref) & (ref > 0.5)
            err_f += list(np.abs(d_field[sl][ok] - ref[ok]) / ref[ok])
            okd = ok & np.isfinite(d_astar[sl])
            err_a += list(np.abs(d_astar[sl][okd] - ref[okd]) / ref[okd])
            if np.isfinite(ref).sum() >= 2:
                n_top += 1
                # Only candidates the reference can evaluate: points a wall-stop leaves just
                # outside its cell-centre polygon (often the agent's own position) are inf there.
                fin = np.isfinite(ref)
                best = int(np.argmin(np.where(fin, ref, np.inf)))
                pick_f = int(np.argmin(np.where(fin, d_field[sl], np.inf)))
                pick_a = int(np.argmin(np.where(fin, d_astar[sl], np.inf)))
                top_f += int(pick_f == best)
                top_a += int(pick_a == best)
                if args.verbose and pick_f != best:
                    print("  mismatch ref", np.round(ref, 3), "field", np.round(d_field[sl], 3))
        print(f"episode {i}: {len(decisions)} decisions, {len(pts)} candidates, {len(goals)} view points", flush=True)
    sim.close()
    print(f"candidates annotated: {n_queries} over {args.episodes} episodes")
    print(f"distance field (build + lookup): {1e3 * t_field / args.episodes:.1f} ms per episode")
    print(f"per-candidate A* (pyastar2d):   {1e3 * t_astar / args.episodes:.1f} ms per episode")
    print(f"speed-up: {t_astar / max(t_field, 1e-9):.0f}x (target >= 100x) with A* to the nearest view point only")
    print(f"per-candidate multi-goal A* (one search per view point, extrapolated x{n_goals / args.episodes:.0f}): "
          f"{t_astar * n_goals / args.episodes / max(t_field, 1e-9):.0f}x")
    print(f"mean relative error vs exact: field {100 * np.mean(err_f):.2f}% (target <= 1.5%), A* {100 * np.mean(err_a):.2f}%")
    print(f"top-1 agreement vs exact over {n_top} decisions: field {100 * top_f / max(n_top, 1):.1f}% (target >= 99%), "
          f"A* {100 * top_a / max(n_top, 1):.1f}%")


if __name__ == "__main__":
    main()
