"""The authors' decision view (issue 9): rendering and GenData throughput at 1920x1080 and
960x540, and what the oracle-greedy agent does in it (success, SPL, candidates per
decision, escape moves), with the default rule and with the paper's pure rule.

    python benchmarks/bench_view.py [--houses 20] [--res-factor 2] [--frames 60] [--episodes 6]

Targets: GenData >= 10 samples/s per core at 1920x1080 and >= 25 at 960x540; oracle
success >= 95%; escape moves on < 10% of decisions.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
os.environ.setdefault("LP_NUM_THREADS", "1")  # one core = one llvmpipe thread: "per core" means what it says

import numpy as np  # noqa: E402

from compassnav.config import load_config  # noqa: E402
from compassnav.data.config import GenDataConfig  # noqa: E402
from compassnav.data.filters import FilterConfig, loop_check  # noqa: E402
from compassnav.data.generate import generate_dataset  # noqa: E402
from compassnav.decision.config import GreedyPolicyConfig  # noqa: E402
from compassnav.rollout import OracleAgentConfig, oracle_greedy  # noqa: E402
from compassnav.sim.config import SimConfig  # noqa: E402
from compassnav.sim.episodes import sample_objectnav_episodes  # noqa: E402
from compassnav.sim.geodesic import DistanceFieldCache  # noqa: E402
from compassnav.sim.procedural.simulator import ProceduralSimulator  # noqa: E402
from compassnav.sim.types import Pose  # noqa: E402

PURE_RULE = GreedyPolicyConfig(choose_by_reached=False, visit_penalty=0.0, escape="none")
"""App. C.2 verbatim: "the action with the shortest distance", nothing added."""


def render_fps(res_factor: int, frames: int) -> float:
    sim = ProceduralSimulator(SimConfig.model_validate({"camera": {"res_factor": res_factor}}))
    try:
        sid = sim.scenes("val")[0]
        sim.load_scene(sid)
        free = sim.navgrid.free_points()
        rng = np.random.default_rng(0)
        poses = [Pose(float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi)))
                 for p in free[rng.integers(len(free), size=frames)]]
        sim.render_at(poses[0])  # warm up
        t0 = time.perf_counter()
        for p in poses:
            sim.render_at(p)
        return frames / (time.perf_counter() - t0)
    finally:
        sim.close()


def gendata_rate(res_factor: int, episodes: int) -> tuple[int, float]:
    cfg = load_config(GenDataConfig, None, [f"sim.camera.res_factor={res_factor}", "split=val"])
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        m = generate_dataset(cfg, episodes=episodes, seed=0, out=f"{d}/rft", workers=1)
        return m["counts"]["samples"], time.perf_counter() - t0


def agent_figures(split: str, houses: int, res_factor: int, policy: GreedyPolicyConfig) -> dict[str, float]:
    sim = ProceduralSimulator(SimConfig.model_validate({"camera": {"res_factor": res_factor}}))
    cache = DistanceFieldCache()
    ok = spl = decisions = escapes = cands = loops = 0.0
    try:
        for i in range(houses):
            sid = sim.scenes(split)[i]
            sim.load_scene(sid)
            ep = sample_objectnav_episodes(sid, sim.navgrid, sim.objects, 1, seed=0, config=sim.config.episodes,
                                           cache=cache, success_distance=sim.success_distance)[0]
            rollout = oracle_greedy(sim, ep, OracleAgentConfig(policy=policy), cache)
            steps = list(rollout)
            ok += rollout.measures["success"]
            spl += rollout.measures["spl"]
            decisions += len(steps)
            escapes += sum(s.choice.escape for s in steps)
            cands += sum(len(s.view.candidates) for s in steps)
            positions = np.array([[s.pose.x, s.pose.y] for s in steps]).reshape(-1, 2)
            moved = np.array([s.execution.moved for s in steps])
            loops += int(len(steps) > 0 and not loop_check(positions, moved, FilterConfig()).keep)
    finally:
        sim.close()
    return {"sr": ok / houses, "spl": spl / houses, "decisions": decisions, "escape_share": escapes / max(decisions, 1),
            "candidates": cands / max(decisions, 1), "loops": loops}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--houses", type=int, default=20, help="one ObjectNav episode in each of the first N houses per split")
    ap.add_argument("--res-factor", type=int, default=2, help="view for the agent figures (geometry is the same at any size)")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--episodes", type=int, default=6, help="GenData episodes per resolution")
    args = ap.parse_args()
    print(f"cores={os.cpu_count()}, LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}, load {os.getloadavg()[0]:.2f}")
    for rf in (1, 2):
        w, h = 1920 // rf, 1080 // rf
        fps = render_fps(rf, args.frames)
        n, dt = gendata_rate(rf, args.episodes)
        print(f"{w}x{h}: gl render {fps:.1f} FPS; GenData {n} samples in {dt:.1f} s = {n / dt:.1f} samples/s "
              f"(1 worker, start-up included), load {os.getloadavg()[0]:.2f}")
    for name, policy in (("default rule", GreedyPolicyConfig()), ("pure rule (App. C.2)", PURE_RULE)):
        for split in ("val", "test"):
            f = agent_figures(split, args.houses, args.res_factor, policy)
            print(f"{name}, {split} houses 0-{args.houses - 1} at res_factor {args.res_factor}: SR {f['sr']:.3f}, "
                  f"SPL {f['spl']:.3f}, {f['decisions']:.0f} decisions, {f['candidates']:.2f} candidates/decision, "
                  f"escape moves {f['escape_share']:.1%}, loop-filtered episodes {f['loops']:.0f}")


if __name__ == "__main__":
    main()
