"""Evaluation throughput: episodes per minute with the oracle policy and the oracle stop,
1 vs 2 workers, and the runner's own overhead per decision (render + APM + explored map +
oracle annotation + overlay + measures) at 1920x1080 on one core.

    python benchmarks/bench_eval.py [--episodes 12] [--width 640 --height 480] [--overhead-episodes 2]

Issue 11 targets: >= 1.7x with 2 workers; < 100 ms runner overhead per decision at
1920x1080 on one core. Worker start-up (spawn, imports, first house) is included in the
episodes-per-minute figures, as a user would see it; step logs, maps and GIFs are written
as by default.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from collections import defaultdict

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
os.environ.setdefault("LP_NUM_THREADS", "1")  # one llvmpipe thread per process: one worker = one core

from compassnav.config import load_config  # noqa: E402
from compassnav.eval.config import EvalConfig  # noqa: E402
from compassnav.eval.run import run_eval  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and its finished children (worker processes)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def throughput(cfg: EvalConfig, episodes: int, workers: int) -> tuple[float, float, dict]:
    """(wall seconds, CPU seconds, overall results): on a shared machine the CPU seconds
    per episode show whether the work parallelises when the wall clock cannot."""
    with tempfile.TemporaryDirectory() as d:
        t0, c0 = time.perf_counter(), _cpu()
        res = run_eval(cfg, episodes, f"{d}/run", workers=workers, progress=False)
        return time.perf_counter() - t0, _cpu() - c0, res["overall"]


def _timed(fn, bucket: dict, key: str):
    def wrapper(*a, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            bucket[key] += time.perf_counter() - t0
    return wrapper


def overhead(cfg: EvalConfig, episodes: int) -> tuple[int, dict[str, float]]:
    """Seconds per decision of each part of the loop, in this process pinned to one core."""
    from compassnav.eval import chooser as chooser_mod
    from compassnav.eval.episode import EpisodeEvaluator
    from compassnav.rollout import measures as measures_mod

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    t: dict[str, float] = defaultdict(float)
    draw = chooser_mod.draw_candidates
    chooser_mod.draw_candidates = _timed(draw, t, "overlay")
    update = measures_mod.Measures.update
    measures_mod.Measures.update = _timed(update, t, "measures")
    decisions = 0
    try:
        with tempfile.TemporaryDirectory() as d:
            ev = EpisodeEvaluator(cfg, d)
            ev.runner.perceive = _timed(ev.runner.perceive, t, "perceive (explored map + APM + oracle)")
            ev.runner.act = _timed(ev.runner.act, t, "act (kinematics + render next frame)")
            ev.run(0)  # warm-up: numba compiles, first house, distance fields
            t.clear()
            t0 = time.perf_counter()
            for i in range(1, episodes + 1):
                decisions += ev.run(i)["decisions"]
            t["total (whole episode, incl. logs)"] = time.perf_counter() - t0
            ev.close()
    finally:
        chooser_mod.draw_candidates = draw
        measures_mod.Measures.update = update
    return decisions, {k: v / max(1, decisions) for k, v in t.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--overhead-episodes", type=int, default=2)
    args = ap.parse_args()
    cfg = load_config(EvalConfig, None, [f"sim.camera.width={args.width}", f"sim.camera.height={args.height}"])
    print(f"oracle policy + oracle stop, {args.episodes} val episodes at {args.width}x{args.height}, cores={os.cpu_count()}")
    base = None
    for w in args.workers:
        dt, cpu, o = throughput(cfg, args.episodes, w)
        rate = 60.0 * args.episodes / dt
        base = base or rate
        load = os.getloadavg()[0]  # shared machines skew the figures
        print(f"workers={w}: {args.episodes} episodes in {dt:.1f} s = {rate:.1f} episodes/min, speed-up x{rate / base:.2f}, "
              f"{cpu / args.episodes:.2f} CPU s/episode (SR {o['sr']:.2f}, SPL {o['spl']:.2f}, "
              f"{o['decisions']:.1f} decisions/episode), load average {load:.2f}")
    big = load_config(EvalConfig, None, ["sim.camera.width=1920", "sim.camera.height=1080",
                                         "artifacts.frames=false", "artifacts.video=false", "artifacts.trajectory_map=false"])
    n, parts = overhead(big, args.overhead_episodes)
    print(f"runner overhead at 1920x1080, one core, {n} decisions (artifacts off), per decision:")
    for k, v in parts.items():
        print(f"  {k}: {1000 * v:.1f} ms")


if __name__ == "__main__":
    main()
