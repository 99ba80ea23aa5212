"""APM, explored-map update and overlay: milliseconds per 640x480 frame.

Frames are rendered by the procedural simulator at random navigable poses of a few val
houses; timing excludes rendering. Targets: APM < 5 ms, overlay < 3 ms.

    .venv/bin/python benchmarks/bench_apm.py [--frames 100]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from compassnav.decision import ExploredMap, draw_candidates, propose
from compassnav.sim.config import SimConfig
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.procedural.simulator import ProceduralSimulator
from compassnav.sim.types import Pose


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--width", type=int, default=640)
    args = ap.parse_args()
    cfg = SimConfig.model_validate({"camera": {"width": args.width, "height": args.width * 3 // 4}})
    sim = ProceduralSimulator(cfg)
    rng = np.random.default_rng(0)
    frames = []
    for i in range(args.frames):
        sid = scene_id("val", i % 4)
        house = sim.load_house(sid)
        free = house.navgrid.free_points()
        p = free[rng.integers(len(free))]
        obs = sim.reset_to(sid, Pose(float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi))))
        frames.append((obs, ExploredMap.for_navgrid(house.navgrid)))
    k, h = sim.intrinsics, sim.camera_height
    t_apm = t_map = t_ov = 0.0
    n_cand = 0
    for obs, emap in frames:
        t0 = time.perf_counter()
        emap.update(obs.depth, k, h, obs.pose)
        t1 = time.perf_counter()
        cands = propose(obs.depth, k, h, obs.pose, emap)
        t2 = time.perf_counter()
        draw_candidates(obs.rgb, cands, k, h, chosen_id=cands[-1].id)
        t3 = time.perf_counter()
        t_map += t1 - t0
        t_apm += t2 - t1
        t_ov += t3 - t2
        n_cand += len(cands)
    sim.close()
    n = len(frames)
    print(f"{n} frames at {k.width}x{k.height}, {n_cand / n:.1f} candidates per frame (incl. turn-around)")
    print(f"APM propose:         {1e3 * t_apm / n:.2f} ms per frame (target < 5 ms)")
    print(f"explored-map update: {1e3 * t_map / n:.2f} ms per frame")
    print(f"overlay:             {1e3 * t_ov / n:.2f} ms per frame (target < 3 ms)")


if __name__ == "__main__":
    main()
