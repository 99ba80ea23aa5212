"""Renderer throughput and memory: ``gl`` (moderngl EGL) against ``ray`` (embree + numba).

Renders the same navigable poses of one procedural house with both backends at
320x240 and 640x480 in one process, prints frames per second (RGB + depth + instance
per frame) and the gl/ray ratio, then renders a few thousand frames with each gl
size and checks that resident memory stays flat (the issue's targets: gl >= 200 FPS at
320x240 and >= 80 FPS at 640x480 on a 2-core machine; docs/architecture.md, "Measured",
has the pre-project figures of the alternatives).

    python benchmarks/bench_render.py [--seed 8] [--poses 200] [--memory-frames 3000]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import time

import numpy as np

from compassnav.sim.config import CameraConfig, HouseConfig
from compassnav.sim.procedural.house import generate_house
from compassnav.sim.procedural.renderer import make_renderer
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

SIZES = ((320, 240), (640, 480))
BACKENDS = ("gl", "ray")
TARGET_FPS = {("gl", 320, 240): 200.0, ("gl", 640, 480): 80.0}
WARMUP_FRAMES = 5  # first frames pay for shader / numba compilation and page faults
DEFAULT_SEED = 8  # 9 rooms, 36 objects, ~7k triangles: like the pre-project house (docs/architecture.md)
MEMORY_GROWTH_LIMIT_MB = 20.0  # "flat": well under one frame's worth per 100 frames
PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


def rss_mb() -> float:
    """Current resident set size (not the peak) in MiB, from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE_MB


def navigable_poses(house, count: int, seed: int) -> list[Pose]:
    free = house.navgrid.free_points()
    rng = np.random.default_rng(seed)
    picks = rng.choice(len(free), size=count, replace=len(free) < count)
    yaws = rng.uniform(-math.pi, math.pi, size=count)
    return [
        Pose(float(free[i, 0]), float(free[i, 1]), float(y))
        for i, y in zip(picks, yaws, strict=True)
    ]


def time_backend(
    mesh, intr: CameraIntrinsics, height: float, backend: str, poses: list[Pose]
) -> tuple[float, float]:
    """(frames per second, CPU milliseconds per frame over all threads) over ``poses``.

    One renderer, fresh output arrays each frame, after a warm-up. The CPU figure does
    not depend on what else runs on the machine; FPS does (on a shared 2-core machine
    both cores are rarely ours)."""
    renderer = make_renderer(mesh, Camera(intr, height), backend=backend)
    try:
        for pose in poses[:WARMUP_FRAMES]:
            renderer.render(pose)
        start, cpu = time.perf_counter(), time.process_time()
        for pose in poses:
            renderer.render(pose)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        return len(poses) / wall, 1e3 * cpu / len(poses)
    finally:
        renderer.close()


def memory_check(
    mesh, intr: CameraIntrinsics, height: float, backend: str, poses: list[Pose], frames: int
) -> dict:
    renderer = make_renderer(mesh, Camera(intr, height), backend=backend)
    try:
        for pose in poses[: max(WARMUP_FRAMES, 50)]:
            renderer.render(pose)
        before = rss_mb()
        start = time.perf_counter()
        for k in range(frames):
            renderer.render(poses[k % len(poses)])
        elapsed = time.perf_counter() - start
        after = rss_mb()
    finally:
        renderer.close()
    return {"backend": backend, "size": f"{intr.width}x{intr.height}", "frames": frames,
            "rss_before_mb": before, "rss_after_mb": after, "fps": frames / elapsed}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED, help="house seed")
    ap.add_argument(
        "--poses", type=int, default=200, help="timed poses per backend and size (>= 200)"
    )
    ap.add_argument(
        "--memory-frames", type=int, default=3000, help="frames per gl size in the memory check"
    )
    ap.add_argument(
        "--ray-memory-frames", type=int, default=500, help="frames in the ray memory check"
    )
    ap.add_argument("--json", help="also write the figures to this file")
    ap.add_argument("--furniture", choices=("primitives", "catalog", "auto"), default="primitives",
                    help="what furnishes the house (HouseConfig.furniture; issue 19: catalog)")
    ap.add_argument("--no-ray", action="store_true", help="time gl only (skip the ray backend)")
    args = ap.parse_args(argv)

    camera = CameraConfig()
    hfov = math.radians(camera.hfov_deg)
    t0 = time.perf_counter()
    house = generate_house(args.seed, HouseConfig(furniture=args.furniture))
    print(f"house seed {args.seed} ({args.furniture}): {len(house.rooms)} rooms, {len(house.objects)} objects, "
          f"{house.mesh.num_triangles} triangles (generated in {time.perf_counter() - t0:.2f} s)")  # fmt: skip
    poses = navigable_poses(house, args.poses, args.seed)
    print(f"{len(poses)} navigable poses; camera {camera.height_m} m, HFOV {camera.hfov_deg} deg; "
          f"{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f}")  # fmt: skip

    backends = ("gl",) if args.no_ray else BACKENDS
    fps: dict[tuple[str, int, int], float] = {}
    cpu_ms: dict[tuple[str, int, int], float] = {}
    for w, h in SIZES:
        intr = CameraIntrinsics(w, h, hfov)
        for backend in backends:
            key = (backend, w, h)
            fps[key], cpu_ms[key] = time_backend(house.mesh, intr, camera.height_m, backend, poses)

    print("\n| backend | 320x240 FPS | 640x480 FPS |\n|---|---|---|")
    for backend in backends:
        print(
            f"| {backend} | " + " | ".join(f"{fps[(backend, w, h)]:.1f}" for w, h in SIZES) + " |"
        )
    if "ray" in backends:
        print(
            "| gl/ray | "
            + " | ".join(f"{fps[('gl', w, h)] / fps[('ray', w, h)]:.2f}x" for w, h in SIZES)
            + " |"
        )
    print("\nCPU time per frame (all threads):")
    for backend in backends:
        print(
            f"  {backend}: "
            + ", ".join(f"{w}x{h} {cpu_ms[(backend, w, h)]:.2f} ms" for w, h in SIZES)
        )
    print(f"load average after timing: {os.getloadavg()[0]:.2f}")
    ok = True
    for (backend, w, h), target in TARGET_FPS.items():
        got = fps[(backend, w, h)]
        verdict = "ok" if got >= target else "BELOW TARGET"
        ok &= got >= target
        print(f"target {backend} {w}x{h} >= {target:.0f} FPS: {got:.1f} ({verdict})")

    print("\nmemory (resident set, MiB):")
    memory = []
    checks = [("gl", w, h, args.memory_frames) for w, h in SIZES] + [
        ("ray", 320, 240, args.ray_memory_frames if "ray" in backends else 0)
    ]
    for backend, w, h, frames in checks:
        if frames <= 0:
            continue
        m = memory_check(
            house.mesh, CameraIntrinsics(w, h, hfov), camera.height_m, backend, poses, frames
        )
        growth = m["rss_after_mb"] - m["rss_before_mb"]
        flat = growth < MEMORY_GROWTH_LIMIT_MB
        ok &= flat
        memory.append(m | {"growth_mb": growth, "flat": flat})
        print(f"  {backend} {m['size']}: {frames} frames, RSS {m['rss_before_mb']:.1f} -> "
              f"{m['rss_after_mb']:.1f} ({growth:+.1f}; {'flat' if flat else 'GROWING'}), "
              f"{m['fps']:.1f} FPS")  # fmt: skip
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak RSS of the process: {peak:.1f} MiB")

    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seed": args.seed, "furniture": args.furniture, "poses": len(poses), "triangles": house.mesh.num_triangles,
                       "fps": {f"{b} {w}x{h}": v for (b, w, h), v in fps.items()},
                       "cpu_ms_per_frame": {f"{b} {w}x{h}": v for (b, w, h), v in cpu_ms.items()},
                       "memory": memory, "load_average": os.getloadavg()[0]}, f, indent=2)  # fmt: skip
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
