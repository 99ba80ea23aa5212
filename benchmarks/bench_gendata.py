"""Compass-Data generation throughput: annotated samples per second, end to end
(render, APM, oracle annotation, overlay, image encode, parquet write), 1 and 2 workers.

    python benchmarks/bench_gendata.py [--episodes 32] [--width 640 --height 480] [--render-threads 1]
        [--furniture primitives|catalog|auto] [--model-triangles N|null]

Issue 5 targets: >= 25 samples/s per core at 640x480, >= 1.7x with 2 workers. Worker
start-up (spawn, imports, first house) is included, as a user would see it. Issue 9: the
same at the authors' view, ``--width 1920 --height 1080`` (>= 10 per core) and ``--width 960
--height 540`` (>= 25 per core).

Besides wall time, each run reports the CPU time it used (this process, its llvmpipe
threads and its worker processes): samples per CPU-second is the per-core rate, and it
moves far less than wall time when other jobs share the machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
RENDER_THREADS_DEFAULT = "1"
"""llvmpipe threads per process. 1 makes "samples/s per core" mean what it says: one worker
is one core (renderer included). Override with --render-threads or LP_NUM_THREADS."""

from compassnav.config import load_config  # noqa: E402
from compassnav.data.config import GenDataConfig  # noqa: E402
from compassnav.data.generate import generate_dataset  # noqa: E402


def cpu_seconds() -> float:
    """User + system CPU time of this process (all its threads) and its reaped children."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run(cfg: GenDataConfig, episodes: int, workers: int, seed: int) -> tuple[int, float, float, float | None]:
    """(samples, wall seconds, CPU seconds, samples per CPU-second after the first unit) of
    one generation run (workers are joined when it returns). The last is None with worker
    processes (their CPU time is known only once they are reaped); in-process it leaves out
    the start-up (imports, the GL context, the catalog index, the first house), which a
    long run pays once."""
    after_first: list[tuple[float, int]] = []  # (CPU seconds, samples) once the first unit is done

    def on_unit(result, done: int, total: int) -> None:
        if after_first:
            after_first.append((cpu_seconds(), after_first[-1][1] + len(result.samples)))
        else:
            after_first.append((cpu_seconds(), 0))

    with tempfile.TemporaryDirectory() as d:
        t0, c0 = time.perf_counter(), cpu_seconds()
        m = generate_dataset(cfg, episodes=episodes, seed=seed, out=f"{d}/rft", workers=workers, on_unit=on_unit)
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    steady = None
    if workers == 1 and len(after_first) > 1 and after_first[-1][0] > after_first[0][0]:
        steady = after_first[-1][1] / (after_first[-1][0] - after_first[0][0])
    return m["counts"]["samples"], wall, cpu, steady


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--render-threads", default=os.environ.get("LP_NUM_THREADS", RENDER_THREADS_DEFAULT),
                    help="llvmpipe rasteriser threads per process (LP_NUM_THREADS)")
    ap.add_argument("--furniture", choices=("primitives", "catalog", "auto"), default="primitives",
                    help="what furnishes the houses (sim.house.furniture; issue 19: catalog)")
    ap.add_argument("--model-triangles", default=None,
                    help="sim.house.model_triangles: the catalog models' level of detail ('null': the full meshes; "
                    "default: the config's)")
    args = ap.parse_args()
    os.environ["LP_NUM_THREADS"] = str(args.render_threads)  # before any GL context exists
    cfg = load_config(GenDataConfig, None, [f"sim.camera.width={args.width}", f"sim.camera.height={args.height}", "split=val",
                                              f"sim.house.furniture={args.furniture}"]
                      + ([] if args.model_triangles is None else [f"sim.house.model_triangles={args.model_triangles}"]))
    print(f"GenData {args.width}x{args.height}, {args.episodes} val episodes, furniture={args.furniture} "
          f"(model_triangles={cfg.sim.house.model_triangles}), backtracking on, "
          f"cores={os.cpu_count()}, render threads per process={args.render_threads}")
    base = None
    for w in args.workers:
        n, dt, cpu, steady = run(cfg, args.episodes, w, args.seed)
        rate = n / dt
        base = base or rate
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")  # shared machines skew the figures
        print(f"workers={w}: {n} samples in {dt:.1f} s = {rate:.1f} samples/s ({rate / w:.1f} per worker), "
              f"speed-up x{rate / base:.2f}; CPU {cpu:.1f} s = {n / cpu:.1f} samples per CPU-second"
              + (f" ({steady:.1f} after the first unit)" if steady is not None else "")
              + f"; load average {load:.2f}")


if __name__ == "__main__":
    main()
