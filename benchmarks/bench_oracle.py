"""Oracle annotation: one distance field per episode vs per-candidate A*, both measured.

For each val episode the oracle-greedy agent is run and every candidate landing point it
was offered is collected, grouped by decision. The episode's candidates are annotated

* with one fast-marching distance field for the goal set + one vectorised lookup
  (:class:`compassnav.decision.oracle.EpisodeOracle`), timed on *all* candidates; and
* with per-candidate A* from pyastar2d (``pip install pyastar2d``, benchmark-only
  baseline), 8-connected on the navigable grid. A candidate's oracle label is the
  distance to the *nearest goal view point*, and a single-goal A* library answers that
  with one search per (candidate, view point) pair, keeping the minimum. The baseline is
  given the one pruning that keeps the minimum exact: view points are deduplicated per
  grid cell and searched nearest-first (straight line), stopping once the straight-line
  distance to the next one is no shorter than the best path found (a path is never
  shorter than the straight line). ``--no-prune`` searches every view point. Path length
  = Euclidean length of the returned cells (pyastar2d's own cost counts a diagonal as 1,
  FACTS.md). A* is slow, so it runs on ``--astar-decisions`` decisions per episode (all
  of their candidates); its per-episode time is the measured mean time per candidate
  times the episode's candidate count.

Both are scored against the exact shortest path (visibility graph on the grid's free
polygon, :mod:`compassnav.sim.geodesic_reference`): mean relative error, and top-1
agreement (same argmin over each decision's candidates). The field is scored on
``--ref-decisions`` decisions per episode, A* on the decisions it ran on.

    .venv/bin/python benchmarks/bench_oracle.py [--episodes 24] [--ref-decisions 25] [--astar-decisions 4] [--no-prune]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from compassnav.decision.greedy import run_oracle_greedy
from compassnav.decision.oracle import EpisodeOracle
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.geodesic_reference import VisibilityGraph, free_region_from_grid
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.procedural.simulator import ProceduralSimulator

MIN_REF_DISTANCE_M = 0.5
"""Relative errors are taken only where the exact distance exceeds this: a few centimetres
of grid discretisation near a view point would otherwise dominate the mean."""

MAX_DECISIONS = 60
"""Decisions collected per episode (the agent usually succeeds earlier)."""


@dataclass
class AStarResult:
    lengths: np.ndarray  # (N,) metres, inf = no path
    searches: int  # pyastar2d calls made


def astar_nearest_goal(grid: NavigableGrid, points: np.ndarray, goals: np.ndarray, prune: bool = True) -> AStarResult:
    """Per-candidate A* distance to the nearest goal view point: one single-goal pyastar2d
    search per (candidate, view point cell), minimum taken (see module docstring)."""
    import pyastar2d

    weights = np.where(grid.free, 1.0, np.inf).astype(np.float32)
    h, w = grid.shape
    gcells = np.unique(grid.world_to_cell(goals), axis=0)
    gcells = gcells[(gcells[:, 0] >= 0) & (gcells[:, 0] < h) & (gcells[:, 1] >= 0) & (gcells[:, 1] < w)]
    gcells = gcells[grid.free[gcells[:, 0], gcells[:, 1]]]
    out = np.full(len(points), np.inf)
    searches = 0
    for k, (r, c) in enumerate(grid.world_to_cell(points)):
        if not (0 <= r < h and 0 <= c < w) or not grid.free[r, c] or len(gcells) == 0:
            continue
        straight = np.hypot(gcells[:, 0] - r, gcells[:, 1] - c) * grid.cell_size
        best = np.inf
        for j in np.argsort(straight, kind="stable"):
            if prune and straight[j] >= best:
                break
            path = pyastar2d.astar_path(weights, (int(r), int(c)), (int(gcells[j, 0]), int(gcells[j, 1])), allow_diagonal=True)
            searches += 1
            if path is None:
                continue
            steps = np.diff(path.astype(np.float64), axis=0)
            best = min(best, float(np.hypot(steps[:, 0], steps[:, 1]).sum()) * grid.cell_size)
        out[k] = best
    return AStarResult(out, searches)


@dataclass
class Scores:
    """Relative errors and top-1 hits of one method against the exact reference."""

    errors: list[float]
    top_hits: int = 0
    top_n: int = 0

    def add(self, est: np.ndarray, ref: np.ndarray) -> None:
        ok = np.isfinite(ref) & (ref > MIN_REF_DISTANCE_M) & np.isfinite(est)
        self.errors += list(np.abs(est[ok] - ref[ok]) / ref[ok])
        # Only candidates the reference can evaluate: points a wall-stop leaves just outside
        # its cell-centre polygon (often the agent's own position) are inf there.
        fin = np.isfinite(ref)
        if fin.sum() >= 2:
            self.top_n += 1
            self.top_hits += int(np.argmin(np.where(fin, est, np.inf)) == np.argmin(np.where(fin, ref, np.inf)))

    def line(self) -> str:
        mean = 100 * float(np.mean(self.errors)) if self.errors else float("nan")
        top = 100 * self.top_hits / max(self.top_n, 1)
        return f"mean rel. error {mean:5.2f}% ({len(self.errors)} candidates), top-1 agreement {top:5.1f}% ({self.top_n} decisions)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=24, help="val episodes (houses 0..N-1); 24 give >= 150 scored decisions")
    ap.add_argument("--ref-decisions", type=int, default=25, help="decisions per episode scoring the field against the exact reference")
    ap.add_argument("--astar-decisions", type=int, default=4, help="decisions per episode annotated (timed and scored) with per-candidate A*")
    ap.add_argument("--no-prune", action="store_true", help="A*: search every view point, no straight-line pruning")
    ap.add_argument("--width", type=int, default=160)
    args = ap.parse_args()
    cfg = SimConfig.model_validate({"camera": {"width": args.width, "height": args.width * 3 // 4}})
    sim = ProceduralSimulator(cfg)
    rng = np.random.default_rng(0)
    t_field = 0.0  # seconds, all candidates of all episodes
    t_astar = 0.0  # seconds, the A*-annotated candidates only
    n_cands = n_astar = n_search = n_goals = 0
    astar_episode_s: list[float] = []  # per-episode A* time from the measured per-candidate time
    field_scores, field_on_astar, astar_scores = Scores([]), Scores([]), Scores([])
    for i in range(args.episodes):
        sid = scene_id("val", i)
        house = sim.load_house(sid)
        grid = house.navgrid
        ep = sample_objectnav_episodes(
            sid, grid, house.objects, 1, seed=0, config=cfg.episodes, success_distance=cfg.success_distance
        )[0]
        decisions = [np.array([c.landing for c in rec.candidates]) for rec in run_oracle_greedy(sim, ep, MAX_DECISIONS)]
        pts = np.concatenate(decisions)
        offsets = np.cumsum([0] + [len(d) for d in decisions])
        goals = ep.goal_view_points
        t0 = time.perf_counter()
        d_field = EpisodeOracle(grid, goals).distance(pts)  # one field per goal set, built fresh
        t_field += time.perf_counter() - t0
        n_cands += len(pts)
        n_goals += len(goals)

        graph = VisibilityGraph(free_region_from_grid(grid))
        order = rng.permutation(len(decisions))
        ref_pick = order[: args.ref_decisions]
        astar_pick = order[: args.astar_decisions]  # a subset of the reference decisions
        refs = {int(j): np.array([graph.distance(p, goals) for p in pts[offsets[j] : offsets[j + 1]]]) for j in ref_pick}
        for j in ref_pick:
            field_scores.add(d_field[offsets[j] : offsets[j + 1]], refs[int(j)])
        ep_t = 0.0
        ep_n = 0
        for j in astar_pick:
            sl = slice(offsets[j], offsets[j + 1])
            t0 = time.perf_counter()
            res = astar_nearest_goal(grid, pts[sl], goals, prune=not args.no_prune)
            ep_t += time.perf_counter() - t0
            ep_n += len(pts[sl])
            n_search += res.searches
            astar_scores.add(res.lengths, refs[int(j)])
            field_on_astar.add(d_field[sl], refs[int(j)])
        t_astar += ep_t
        n_astar += ep_n
        astar_episode_s.append(ep_t / max(ep_n, 1) * len(pts))
        print(
            f"episode {i}: {len(decisions)} decisions, {len(pts)} candidates, {len(goals)} view points; "
            f"A* {1e3 * ep_t / max(ep_n, 1):.0f} ms/candidate over {ep_n} candidates",
            flush=True,
        )
    sim.close()
    field_ep = t_field / args.episodes
    astar_ep = float(np.mean(astar_episode_s))
    prune = "no pruning" if args.no_prune else "nearest-first, straight-line pruning"
    print()
    print(f"== Oracle annotation, {args.episodes} val episodes, {n_cands} candidates, {n_goals / args.episodes:.0f} view points per goal set ==")
    print(f"distance field (build + lookup, all candidates):  {1e3 * field_ep:8.1f} ms per episode")
    print(f"per-candidate A* (pyastar2d, {prune}):")
    print(f"  measured on {n_astar} candidates: {1e3 * t_astar / max(n_astar, 1):.1f} ms per candidate, "
          f"{n_search / max(n_astar, 1):.1f} searches per candidate, {1e3 * t_astar / max(n_search, 1):.2f} ms per search")
    print(f"  per episode (measured ms/candidate x candidates): {1e3 * astar_ep:8.1f} ms per episode")
    print(f"speed-up, measured: {astar_ep / max(field_ep, 1e-9):.0f}x (target >= 100x)")
    print("accuracy against the exact shortest path (visibility graph):")
    print(f"  distance field:   {field_scores.line()}  (targets: <= 1.5%, >= 99%)")
    print(f"  per-candidate A*: {astar_scores.line()}")
    print(f"  field, same decisions as A*: {field_on_astar.line()}")


if __name__ == "__main__":
    main()
