"""Importing a scene the size of an HM3D house through the ``glb`` backend (issue 20).

    python benchmarks/bench_import.py [--scenes 2] [--episodes 12] [--furniture catalog] [--model-triangles N]

Exports the first ``--scenes`` val houses furnished from the catalog with the artists' full
meshes (``--model-triangles`` unset: 100k+ triangles each, an HM3D house's size; the
houses' default level of detail gives ~30k)
with ``compassnav sim export-scene``'s code, then, on the exported files, measures what a
user of the ``glb`` backend pays: the load of a scene (GLB + semantic GLB + txt, the floor by
ray casting, the grids, view points) and the process's peak RSS after it, the gl frame time
at 1920x1080 (RGB + depth + instances, 12 navigable poses), and GenData samples/s at
1920x1080 and 960x540 with one worker (start-up included) against the same houses built by
the procedural backend, in the same process. One llvmpipe thread (a worker is one core).
Prints a table and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
os.environ.setdefault("LP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from compassnav.config import load_config  # noqa: E402
from compassnav.data.config import GenDataConfig  # noqa: E402
from compassnav.data.generate import generate_dataset  # noqa: E402
from compassnav.sim.config import SimConfig  # noqa: E402
from compassnav.sim.factory import make_simulator  # noqa: E402
from compassnav.sim.habitat_export import export_scenes  # noqa: E402
from compassnav.sim.types import Pose  # noqa: E402

FRAME_POSES = 12
RESOLUTIONS = ((1920, 1080), (960, 540))


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def cpu_seconds() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def frame_ms(sim, scene: str, rng: np.random.Generator) -> float:
    free = sim.load_house(scene).navgrid.free_points()
    poses = [Pose(*map(float, free[i]), float(rng.uniform(-np.pi, np.pi)))
             for i in rng.choice(len(free), FRAME_POSES, replace=False)]
    sim.reset_to(scene, poses[0])
    t0 = time.perf_counter()
    for p in poses:
        sim.render_at(p)
    return 1000 * (time.perf_counter() - t0) / len(poses)


def gendata(sim_sets: list[str], episodes: int, width: int, height: int) -> tuple[float, float]:
    cfg = load_config(GenDataConfig, None, ["split=val", f"sim.camera.width={width}", f"sim.camera.height={height}",
                                            *sim_sets])
    with tempfile.TemporaryDirectory() as d:
        t0, c0 = time.perf_counter(), cpu_seconds()
        m = generate_dataset(cfg, episodes=episodes, seed=0, out=f"{d}/rft", workers=1)
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    n = m["counts"]["samples"]
    return n / wall, n / cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=8, help="GenData episodes per run (4 per house)")
    ap.add_argument("--furniture", default="catalog", choices=("catalog", "primitives"))
    ap.add_argument("--model-triangles", type=int, default=None,
                    help="sim.house.model_triangles of the exported houses (default: none, the full meshes)")
    a = ap.parse_args()
    house = {"furniture": a.furniture, "model_triangles": a.model_triangles}
    out = Path(tempfile.mkdtemp(prefix="bench-import-")) / "ds"
    t0 = time.perf_counter()
    report = export_scenes(out, "val", a.scenes, SimConfig(house=house), episodes_per_scene=0)
    export_s = time.perf_counter() - t0
    tris = [s.triangles for s in report.scenes]
    glb_cfg = SimConfig(backend="glb", scene_dir=str(out), camera={"width": 1920, "height": 1080})
    rng = np.random.default_rng(0)
    rows = []
    with make_simulator(glb_cfg) as sim:
        for scene in sim.scenes("val"):
            rss0, t = peak_rss_mib(), time.perf_counter()
            sim.load_scene(scene)
            load_s = time.perf_counter() - t
            rows.append({"scene": scene, "load_s": round(load_s, 2), "peak_rss_mib": round(peak_rss_mib()),
                         "rss_before_mib": round(rss0), "frame_ms_1080p": round(frame_ms(sim, scene, rng), 1)})
    glb_sets = ["sim.backend=glb", f"sim.scene_dir={out}"]
    proc_sets = [f"sim.house.furniture={a.furniture}",
                 f"sim.house.model_triangles={'null' if a.model_triangles is None else a.model_triangles}"]
    rates = {}
    for w, h in RESOLUTIONS:
        rates[f"{w}x{h}"] = {"glb": gendata(glb_sets, a.episodes, w, h), "procedural": gendata(proc_sets, a.episodes, w, h)}
    print(f"exported {len(tris)} val houses ({a.furniture}): triangles {tris}, {export_s:.1f} s, "
          f"{report.total_bytes / 1e6:.1f} MB; load average {os.getloadavg()[0]:.1f}")
    print("| scene | load (s) | peak RSS after (MiB) | gl frame 1920x1080 (ms) |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['load_s']} | {r['peak_rss_mib']} | {r['frame_ms_1080p']} |")
    print("| GenData, 1 worker | glb: samples/s (per CPU-second) | procedural: samples/s (per CPU-second) |")
    print("|---|---|---|")
    for res, r in rates.items():
        g, p = r["glb"], r["procedural"]
        print(f"| {res} | {g[0]:.1f} ({g[1]:.1f}) | {p[0]:.1f} ({p[1]:.1f}) |")
    print(json.dumps({"bench": "import", "furniture": a.furniture, "triangles": tris, "export_s": round(export_s, 1),
                      "scenes": rows, "gendata": rates}))


if __name__ == "__main__":
    main()
