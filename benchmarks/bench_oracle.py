"""Oracle annotation: one distance field per episode vs per-candidate A*, all measured.

For each val episode the oracle-greedy agent is run and every candidate landing point it
was offered is collected, grouped by decision. The episode's candidates are annotated

* with one distance field for the goal set + one vectorised lookup
  (:class:`compassnav.decision.oracle.EpisodeOracle`), timed on *all* candidates, built
  cold (the grid's corner visibility graph is built too, as for the first goal set of a
  scene) and warm (a further goal set of the same scene: that graph is cached);
* with the fast-marching field alone, as the oracle read it before exact lookups
  (``DistanceField.fmm_lookup``; its time is the fmm march + bilinear reads): the "before";
* with per-candidate A*, 8-connected, diagonal sqrt(2), no corner cutting
  (:func:`astar_8connected` of ``tests/geodesic_reference.py``, numba): the planner the paper
  runs per candidate. A candidate's label is the distance to the *nearest goal view point*,
  which a single-goal planner answers with one search per (candidate, view point) pair,
  keeping the minimum; the baseline gets the one pruning that keeps the minimum exact: view
  points deduplicated per cell and searched nearest-first (straight line), stopping once the
  straight line to the next one is no shorter than the best path found. ``--no-prune``
  searches every view point;
* with a stronger A* that needs one search per candidate: all goal cells as targets, the
  exact Euclidean distance transform to them as heuristic
  (:class:`NearestGoalAStar` of the reference; same lengths);
* with pyastar2d per (candidate, view point), if installed (``pip install pyastar2d``): a
  speed reference only, its diagonal costs 1 and it cuts corners (docs/architecture.md, "Measured").

A* is slow, so it runs on ``--astar-decisions`` decisions per episode (all of their
candidates); its per-episode time is the measured mean time per candidate times the
episode's candidate count.

Everything is scored against the exact shortest path through the grid's free cells (the
visibility graph of ``tests/geodesic_reference.py``, one-cell corridors and pinch
points included): mean relative error, signed mean (the bias), max relative error, max
absolute error (all candidates, also those within ``MIN_REF_DISTANCE_M`` of a view point),
and top-1 agreement (same argmin over each decision's candidates). Fields are scored on
``--ref-decisions`` decisions per episode, A* on the decisions it ran on.

    .venv/bin/python benchmarks/bench_oracle.py [--episodes 24] [--ref-decisions 25] [--astar-decisions 4] [--no-prune]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from compassnav.decision.oracle import EpisodeOracle
from compassnav.rollout import oracle_greedy
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.geodesic import clear_geometry_cache, march
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.procedural.simulator import ProceduralSimulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the exact reference lives with its tests
from geodesic_reference import (  # noqa: E402
    NearestGoalAStar,
    VisibilityGraph,
    astar_8connected,
    free_region_from_grid,
)

MIN_REF_DISTANCE_M = 0.5
"""Relative errors are taken only where the exact distance exceeds this: a few centimetres
near a view point would otherwise dominate the mean (absolute errors cover them)."""

MAX_DECISIONS = 60
"""Decisions collected per episode (the agent usually succeeds earlier)."""

TIMING_REPEATS = 3
"""The field timings are the best of this many runs: the machine is shared, and the minimum is
the least disturbed measurement of the same deterministic work."""


@dataclass
class AStarResult:
    lengths: np.ndarray  # (N,) metres, inf = no path
    searches: int  # single-goal searches made


def _goal_cells(grid: NavigableGrid, goals: np.ndarray) -> np.ndarray:
    h, w = grid.shape
    cells = np.unique(grid.world_to_cell(goals), axis=0)
    cells = cells[(cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)]
    return cells[grid.free[cells[:, 0], cells[:, 1]]]


def astar_per_view_point(grid: NavigableGrid, points: np.ndarray, goals: np.ndarray, search, prune: bool = True) -> AStarResult:
    """Per-candidate distance to the nearest goal view point: one single-goal ``search(start_cell,
    goal_cell) -> metres`` per (candidate, view point cell), minimum taken (module docstring)."""
    h, w = grid.shape
    gcells = _goal_cells(grid, goals)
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
            best = min(best, search((int(r), int(c)), (int(gcells[j, 0]), int(gcells[j, 1]))))
            searches += 1
        out[k] = best
    return AStarResult(out, searches)


def correct_astar_search(grid: NavigableGrid):
    """Single-goal search with correct costs (numba, 8-connected, no corner cutting)."""
    centres = grid.cell_to_world

    def search(start: tuple[int, int], goal: tuple[int, int]) -> float:
        return astar_8connected(grid, centres(np.array([start]))[0], centres(np.array([goal]))[0])

    return search


def pyastar2d_search(grid: NavigableGrid):
    """pyastar2d single-goal search, its polyline measured (its own cost counts a diagonal as 1)."""
    import pyastar2d

    weights = np.where(grid.free, 1.0, np.inf).astype(np.float32)

    def search(start: tuple[int, int], goal: tuple[int, int]) -> float:
        path = pyastar2d.astar_path(weights, start, goal, allow_diagonal=True)
        if path is None:
            return np.inf
        steps = np.diff(path.astype(np.float64), axis=0)
        return float(np.hypot(steps[:, 0], steps[:, 1]).sum()) * grid.cell_size

    return search


@dataclass
class Scores:
    """Errors and top-1 hits of one method against the exact reference."""

    rel: list[float] = field(default_factory=list)  # signed relative errors, ref > MIN_REF_DISTANCE_M
    abs_m: list[float] = field(default_factory=list)  # absolute errors, every finite reference
    top_hits: int = 0
    top_n: int = 0

    def add(self, est: np.ndarray, ref: np.ndarray) -> None:
        fin = np.isfinite(ref) & np.isfinite(est)
        ok = fin & (ref > MIN_REF_DISTANCE_M)
        self.rel += list((est[ok] - ref[ok]) / ref[ok])
        self.abs_m += list(np.abs(est[fin] - ref[fin]))
        # Only candidates the reference can evaluate: points a wall-stop leaves just outside
        # the free-cell polygon (often the agent's own position) are inf there.
        fin = np.isfinite(ref)
        if fin.sum() >= 2:
            self.top_n += 1
            self.top_hits += int(np.argmin(np.where(fin, est, np.inf)) == np.argmin(np.where(fin, ref, np.inf)))

    def line(self) -> str:
        r = np.asarray(self.rel) if self.rel else np.full(1, np.nan)
        a = np.asarray(self.abs_m) if self.abs_m else np.full(1, np.nan)
        top = 100 * self.top_hits / max(self.top_n, 1)
        return (
            f"mean {100 * np.mean(np.abs(r)):6.3f}%  signed {100 * np.mean(r):+7.3f}%  "
            f"too long {100 * np.mean(r > 1e-9):5.1f}%  max {100 * np.max(np.abs(r)):6.2f}%  "
            f"max abs {100 * np.max(a):5.1f} cm ({len(r)} candidates)  "
            f"top-1 {top:5.1f}% ({self.top_hits}/{self.top_n} decisions)"
        )


def best_of(fn, repeats: int = TIMING_REPEATS) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=24, help="val episodes (houses 0..N-1); 24 give >= 150 scored decisions")
    ap.add_argument("--ref-decisions", type=int, default=25, help="decisions per episode scoring the fields against the exact reference")
    ap.add_argument("--astar-decisions", type=int, default=4, help="decisions per episode annotated (timed and scored) with per-candidate A*")
    ap.add_argument("--no-prune", action="store_true", help="per-view-point A*: search every view point, no straight-line pruning")
    ap.add_argument("--res-factor", type=int, default=12, help="the default view's 1920x1080 divided by this (12: 160x90)")
    args = ap.parse_args()
    try:
        import pyastar2d  # noqa: F401

        have_pyastar = True
    except ImportError:
        have_pyastar = False
    cfg = SimConfig.model_validate({"camera": {"res_factor": args.res_factor}})
    sim = ProceduralSimulator(cfg)
    rng = np.random.default_rng(0)
    t_cold = t_warm = t_fmm = 0.0  # seconds per episode summed, all candidates
    n_cands = n_goals = 0
    astar_names = ["A* per view point (correct costs)", "A* nearest goal, one search (correct costs)"]
    if have_pyastar:
        astar_names.append("pyastar2d per view point (wrong diagonal costs)")
    astar_time = {k: 0.0 for k in astar_names}  # seconds on the A*-annotated candidates
    astar_searches = {k: 0 for k in astar_names}
    n_astar = 0
    astar_episode_s: dict[str, list[float]] = {k: [] for k in astar_names}
    exact, before, exact_on_astar = Scores(), Scores(), Scores()
    astar_scores = {k: Scores() for k in astar_names}
    for i in range(args.episodes):
        sid = scene_id("val", i)
        house = sim.load_house(sid)
        grid = house.navgrid
        ep = sample_objectnav_episodes(
            sid, grid, house.objects, 1, seed=0, config=cfg.episodes, success_distance=cfg.success_distance
        )[0]
        decisions = [np.array([c.landing for c in rec.view.candidates]) for rec in oracle_greedy(sim, ep, max_decisions=MAX_DECISIONS)]
        pts = np.concatenate(decisions)
        offsets = np.cumsum([0] + [len(d) for d in decisions])
        goals = ep.goal_view_points

        def cold(goals=goals, grid=grid, pts=pts):
            clear_geometry_cache()  # as for a scene's first goal set
            return EpisodeOracle(grid, goals).distance(pts)

        t, d_exact = best_of(cold)
        t_cold += t
        t, _ = best_of(lambda goals=goals, grid=grid, pts=pts: EpisodeOracle(grid, goals).distance(pts))
        t_warm += t
        f = EpisodeOracle(grid, goals).field
        t, d_fmm = best_of(lambda f=f, pts=pts: (march(f.grid, f.goal_points), f.fmm_lookup(pts))[1])
        t_fmm += t
        n_cands += len(pts)
        n_goals += len(goals)

        graph = VisibilityGraph(free_region_from_grid(grid))
        order = rng.permutation(len(decisions))
        ref_pick = order[: args.ref_decisions]
        astar_pick = order[: args.astar_decisions]  # a subset of the reference decisions
        refs = {int(j): np.array([graph.distance(p, goals) for p in pts[offsets[j] : offsets[j + 1]]]) for j in ref_pick}
        for j in ref_pick:
            sl = slice(offsets[j], offsets[j + 1])
            exact.add(d_exact[sl], refs[int(j)])
            before.add(d_fmm[sl], refs[int(j)])
        searches = {
            astar_names[0]: correct_astar_search(grid),
            **({astar_names[2]: pyastar2d_search(grid)} if have_pyastar else {}),
        }
        nearest = NearestGoalAStar(grid, goals)
        ep_t = {k: 0.0 for k in astar_names}
        ep_n = 0
        for j in astar_pick:
            sl = slice(offsets[j], offsets[j + 1])
            for name in astar_names:
                t0 = time.perf_counter()
                if name == astar_names[1]:
                    lengths = np.array([nearest.distance(p) for p in pts[sl]])
                    astar_searches[name] += len(pts[sl])
                else:
                    res = astar_per_view_point(grid, pts[sl], goals, searches[name], prune=not args.no_prune)
                    lengths = res.lengths
                    astar_searches[name] += res.searches
                ep_t[name] += time.perf_counter() - t0
                astar_scores[name].add(lengths, refs[int(j)])
            ep_n += len(pts[sl])
            exact_on_astar.add(d_exact[sl], refs[int(j)])
        n_astar += ep_n
        for name in astar_names:
            astar_time[name] += ep_t[name]
            astar_episode_s[name].append(ep_t[name] / max(ep_n, 1) * len(pts))
        print(
            f"episode {i}: {len(decisions)} decisions, {len(pts)} candidates, {len(goals)} view points; "
            f"A* per view point {1e3 * ep_t[astar_names[0]] / max(ep_n, 1):.0f} ms/candidate over {ep_n} candidates",
            flush=True,
        )
    sim.close()
    ne = args.episodes
    prune = "no pruning" if args.no_prune else "nearest-first, straight-line pruning"
    print()
    print(f"== Oracle annotation, {ne} val episodes, {n_cands} candidates, {n_goals / ne:.0f} view points per goal set ==")
    print(f"load average {os.getloadavg()[0]:.2f}; field times best of {TIMING_REPEATS}")
    print(f"exact field (ours), cold (incl. the grid's corner graph): {1e3 * t_cold / ne:8.1f} ms per episode")
    print(f"exact field (ours), warm (corner graph cached):           {1e3 * t_warm / ne:8.1f} ms per episode")
    print(f"fmm field only (before: march + bilinear reads):          {1e3 * t_fmm / ne:8.1f} ms per episode")
    print(f"per-candidate A* ({prune}), measured on {n_astar} candidates:")
    for name in astar_names:
        per_ep = float(np.mean(astar_episode_s[name]))
        print(
            f"  {name:48s} {1e3 * astar_time[name] / max(n_astar, 1):8.2f} ms per candidate, "
            f"{astar_searches[name] / max(n_astar, 1):6.1f} searches each, {1e3 * per_ep:9.1f} ms per episode, "
            f"speed-up of the exact field (cold): {per_ep / max(t_cold / ne, 1e-9):6.0f}x"
        )
    print("accuracy against the exact shortest path through the free cells (visibility graph):")
    print(f"  exact field (ours):        {exact.line()}")
    print(f"  fmm field only (before):   {before.line()}")
    for name in astar_names:
        print(f"  {name:48s} {astar_scores[name].line()}")
    print(f"  exact field, same decisions as A*: {exact_on_astar.line()}")
    print("targets: mean <= 0.5%, top-1 >= 99.5%, speed-up vs correct per-candidate A* >= 100x")


if __name__ == "__main__":
    main()
