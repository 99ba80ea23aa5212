"""gl frame cost at the authors' view (issue 9): the generic shader in one pass (the
renderer before issue 9 item 6), the per-material programs in one pass, the colour +
depth pass GenData's ObjectNav frames use (instance ids deferred), and that pass with back
faces culled (what the simulator renders houses with), in one process.

    python benchmarks/bench_render_view.py [--width 960 --height 540] [--houses 3] [--poses 10]

CPU milliseconds per frame (process time: the llvmpipe thread included), one llvmpipe
thread, the variants interleaved pose by pose so that load from other jobs hits them alike.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("LP_NUM_THREADS", "1")  # before any GL context exists

import numpy as np  # noqa: E402

from compassnav.sim.procedural.house import generate_house  # noqa: E402
from compassnav.sim.procedural.render_gl import GLRenderer  # noqa: E402
from compassnav.sim.types import Camera, CameraIntrinsics, Pose  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=540)
    ap.add_argument("--houses", type=int, default=3)
    ap.add_argument("--poses", type=int, default=10)
    args = ap.parse_args()
    cam = Camera(CameraIntrinsics(args.width, args.height, math.radians(131.0)), 1.5, -0.45)
    rng = np.random.default_rng(0)
    names = ("generic, one pass", "per material, one pass", "per material, colour + depth",
             "per material, colour + depth, back faces culled")
    cpu = dict.fromkeys(names, 0.0)
    frames = 0
    for seed in range(args.houses):
        house = generate_house(seed)
        free = house.navgrid.free_points()
        poses = [Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
                 for x, y in free[rng.choice(len(free), args.poses, replace=False)]]
        with GLRenderer(house.mesh, cam, per_material=False) as generic, GLRenderer(house.mesh, cam) as special, \
                GLRenderer(house.mesh, cam, cull_back_faces=True) as culled:
            calls = (generic.render, special.render, special.render_color_depth, culled.render_color_depth)
            for fn in calls:
                fn(poses[0])  # shader variants compile on first use
            for pose in poses:
                for name, fn in zip(names, calls, strict=True):
                    c0 = time.process_time()
                    fn(pose)
                    cpu[name] += time.process_time() - c0
                frames += 1
    base = cpu[names[0]]
    print(f"gl at the authors' view {args.width}x{args.height}, {frames} frames in {args.houses} houses, "
          f"LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}, load average {os.getloadavg()[0]:.2f}")
    for name in names:
        print(f"  {name}: {cpu[name] / frames * 1000:.1f} ms CPU per frame, x{base / cpu[name]:.2f}")


if __name__ == "__main__":
    main()
