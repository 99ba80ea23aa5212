"""The catalog models' level of detail (issue 19, throughput): what it costs to make, what
it saves per frame, and what it looks like.

    python benchmarks/bench_lod.py [--budget 1500] [--houses 4] [--poses 12] [--width 960 --height 540]
        [--sheet docs/img/lod-comparison.jpg] [--simplify-all] [--cull-houses 4] [--occlusion-houses 4]

1. Houses: val houses 0..N-1 furnished from the catalog with the artists' full meshes and
   with ``sim.house.model_triangles=BUDGET`` (same layout, same pieces): triangles per
   house, CPU s to build a house from a warm model cache, and CPU ms per colour + depth gl
   frame at the same poses, the two renderers interleaved pose by pose (one llvmpipe
   thread) so load from other jobs hits both alike.
2. ``--simplify-all``: every mapped model loaded and simplified into a fresh cache, the
   one-off cost a machine pays once (then each process reads the cache).
3. ``--sheet``: the goal categories' four densest models, full mesh left, level of detail
   right, drawn by the gl renderer, for the eye.
4. ``--cull-houses N``: val houses 0..N-1 at BUDGET, CPU ms per colour + depth frame with the
   models' closed pieces back-face culled (``SceneMesh.closed``) against the same mesh with
   the flags dropped (every catalog face unculled, as before), interleaved pose by pose, and
   how many pixels differ.
5. ``--openings-houses N``: val houses 0..N-1 at BUDGET with their doors and windows
   (``sim.house.openings``, the default) and without: triangles a house, CPU s to build one,
   CPU ms a colour + depth frame, interleaved pose by pose.
6. ``--occlusion-houses N``: val houses 0..N-1, catalog (at BUDGET) and primitives, CPU ms a
   colour + depth frame with the walls' occlusion culling (``SceneMesh.occluders``) against
   the same mesh without occluders, interleaved pose by pose, and how many frames differ
   at all (none may).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LP_NUM_THREADS", "1")  # before any GL context exists

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from compassnav.sim.assets.library import AssetLibrary  # noqa: E402
from compassnav.sim.assets.model_cache import ModelCache  # noqa: E402
from compassnav.sim.assets.review import SheetLayout, model_tile  # noqa: E402
from compassnav.sim.assets.source import furniture_library  # noqa: E402
from compassnav.sim.config import HouseConfig, SimConfig  # noqa: E402
from compassnav.sim.mesh import Material  # noqa: E402
from compassnav.sim.procedural.house import generate_house  # noqa: E402
from compassnav.sim.procedural.render_gl import GLRenderer  # noqa: E402
from compassnav.sim.procedural.renderer import HOUSE_MESHES_ARE_CLOSED  # noqa: E402
from compassnav.sim.types import GOAL_CATEGORIES, Camera, CameraIntrinsics, Pose  # noqa: E402

MODELS_PER_CATEGORY = 4
SHEET_TILE_PX = 160
JPEG_QUALITY = 88


def _random_poses(house, n: int, rng: np.random.Generator) -> list[Pose]:
    free = house.navgrid.free_points()
    return [Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
            for x, y in free[rng.choice(len(free), n, replace=False)]]  # fmt: skip


def _build(configs: dict[str, HouseConfig], seed: int, build: dict[str, float], tris: dict[str, list[int]]) -> dict:
    """House ``seed`` under each config, its models already in memory (a warm cache): the
    CPU seconds of the second build added to ``build``, its triangles to ``tris``."""
    built = {}
    for name, cfg in configs.items():
        generate_house(seed, cfg)  # models into memory (and the disk cache)
        c0 = time.process_time()
        built[name] = generate_house(seed, cfg)
        build[name] += time.process_time() - c0
        tris[name].append(len(built[name].mesh.faces))
    return built


def _interleaved(meshes: dict, cam: Camera, poses: list[Pose], cpu: dict[str, float]) -> list[dict]:
    """Colour + depth of every pose in every mesh, the meshes interleaved pose by pose so
    load from other jobs hits them alike; CPU seconds added to ``cpu``; the frames per pose."""
    renderers = {k: GLRenderer(m, cam, cull_back_faces=HOUSE_MESHES_ARE_CLOSED) for k, m in meshes.items()}
    frames = []
    try:
        for r in renderers.values():
            r.render_color_depth(poses[0])  # shaders compile on first use
        for pose in poses:
            out = {}
            for name, r in renderers.items():
                c0 = time.process_time()
                out[name] = r.render_color_depth(pose)
                cpu[name] += time.process_time() - c0
            frames.append(out)
    finally:
        for r in renderers.values():
            r.close()
    return frames


def houses(args: argparse.Namespace) -> None:
    view = SimConfig().camera
    cam = Camera(CameraIntrinsics(args.width, args.height, math.radians(view.hfov_deg)), view.height_m, view.pitch_rad)
    budgets = {"full meshes": None, f"model_triangles={args.budget}": args.budget}
    rng = np.random.default_rng(0)
    cpu = dict.fromkeys(budgets, 0.0)
    build = dict.fromkeys(budgets, 0.0)
    tris = {k: [] for k in budgets}
    frames = 0
    for seed in range(args.houses):
        configs = {name: HouseConfig(furniture="catalog", model_triangles=budget) for name, budget in budgets.items()}
        built = _build(configs, seed, build, tris)
        poses = _random_poses(next(iter(built.values())), args.poses, rng)
        frames += len(_interleaved({k: h.mesh for k, h in built.items()}, cam, poses, cpu))
    print(f"catalog houses val 0..{args.houses - 1}, {frames} poses, colour + depth at {args.width}x{args.height}, "
          f"LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}, load average {os.getloadavg()[0]:.2f}")
    base = cpu["full meshes"]
    for name in budgets:
        print(f"  {name}: {np.mean(tris[name]) / 1000:.0f}k triangles a house (min {min(tris[name]) / 1000:.0f}k, "
              f"max {max(tris[name]) / 1000:.0f}k), build {build[name] / args.houses:.2f} CPU s a house (warm cache), "
              f"{cpu[name] / frames * 1000:.1f} CPU ms a frame (x{base / cpu[name]:.2f})")


def cull_ab(args: argparse.Namespace) -> None:
    view = SimConfig().camera
    cam = Camera(CameraIntrinsics(args.width, args.height, math.radians(view.hfov_deg)), view.height_m, view.pitch_rad)
    rng = np.random.default_rng(0)
    names = ("unculled (closed=None)", "closed pieces culled")
    cpu = dict.fromkeys(names, 0.0)
    frames = closed = total = 0
    depth_px = rgb_abs = 0.0
    for seed in range(args.cull_houses):
        house = generate_house(seed, HouseConfig(furniture="catalog", model_triangles=args.budget))
        textured = house.mesh.material[house.mesh.faces[:, 0]] == Material.TEXTURED
        closed += int((house.mesh.closed & textured).sum())
        total += int(textured.sum())
        meshes = {names[0]: dataclasses.replace(house.mesh, closed=None), names[1]: house.mesh}
        for out in _interleaved(meshes, cam, _random_poses(house, args.poses, rng), cpu):
            (rgb_a, depth_a), (rgb_b, depth_b) = out.values()
            depth_px += float((depth_a != depth_b).mean())
            rgb_abs += float(np.abs(rgb_a.astype(np.int16) - rgb_b).mean())
            frames += 1
    print(f"catalog houses val 0..{args.cull_houses - 1} at {args.budget}, {frames} poses, colour + depth at "
          f"{args.width}x{args.height}, LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}, load average "
          f"{os.getloadavg()[0]:.2f}; {closed / total:.0%} of the textured triangles on closed pieces")
    for name in names:
        print(f"  {name}: {cpu[name] / frames * 1000:.1f} CPU ms a frame")
    print(f"  pixels whose depth differs {depth_px / frames:.2e}, mean |RGB difference| {rgb_abs / frames:.4f}")


def openings_ab(args: argparse.Namespace) -> None:
    view = SimConfig().camera
    cam = Camera(CameraIntrinsics(args.width, args.height, math.radians(view.hfov_deg)), view.height_m, view.pitch_rad)
    rng = np.random.default_rng(0)
    names = ("doors and windows", "plain walls")
    cpu, build = dict.fromkeys(names, 0.0), dict.fromkeys(names, 0.0)
    tris: dict[str, list[int]] = {k: [] for k in names}
    frames = openings = 0
    for seed in range(args.openings_houses):
        configs = {name: HouseConfig(furniture="catalog", model_triangles=args.budget, openings=on)
                   for name, on in zip(names, (True, False), strict=True)}  # fmt: skip
        built = _build(configs, seed, build, tris)
        openings += len(built[names[0]].openings)
        poses = _random_poses(built[names[0]], args.poses, rng)
        frames += len(_interleaved({k: h.mesh for k, h in built.items()}, cam, poses, cpu))
    n = args.openings_houses
    print(f"catalog houses val 0..{n - 1} at {args.budget}, {openings / n:.1f} doors and windows a house, {frames} poses, "
          f"colour + depth at {args.width}x{args.height}, LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}, "
          f"load average {os.getloadavg()[0]:.2f}")
    for name in names:
        print(f"  {name}: {np.mean(tris[name]) / 1000:.1f}k triangles a house, build {build[name] / n:.2f} CPU s a house, "
              f"{cpu[name] / frames * 1000:.1f} CPU ms a frame")


def occlusion_ab(args: argparse.Namespace) -> None:
    view = SimConfig().camera
    cam = Camera(CameraIntrinsics(args.width, args.height, math.radians(view.hfov_deg)), view.height_m, view.pitch_rad)
    names = ("all pieces in the frustum", "pieces the walls hide dropped")
    for furniture in ("catalog", "primitives"):
        rng = np.random.default_rng(0)
        cpu = dict.fromkeys(names, 0.0)
        frames = differing = 0
        for seed in range(args.occlusion_houses):
            house = generate_house(seed, HouseConfig(furniture=furniture, model_triangles=args.budget))
            meshes = {names[0]: dataclasses.replace(house.mesh, occluders=None), names[1]: house.mesh}
            for out in _interleaved(meshes, cam, _random_poses(house, args.poses, rng), cpu):
                a, b = out.values()
                differing += not all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
                frames += 1
        print(f"{furniture} houses val 0..{args.occlusion_houses - 1}, {frames} poses, colour + depth at "
              f"{args.width}x{args.height}, LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}, load average "
              f"{os.getloadavg()[0]:.2f}; frames that differ: {differing}")
        for name in names:
            print(f"  {name}: {cpu[name] / frames * 1000:.1f} CPU ms a frame (x{cpu[names[0]] / cpu[name]:.2f})")


def simplify_all(budget: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        library = AssetLibrary.installed(max_triangles=budget, cache=ModelCache(Path(d)))
        ids = sorted(library.cmap.models(library.catalog))
        t0 = time.process_time()
        total = sum(library.mesh(i).num_triangles for i in ids)
        took = time.process_time() - t0
        size = sum(f.stat().st_size for f in Path(d).iterdir())
    full = AssetLibrary.installed()
    before = sum(full.mesh(i).num_triangles for i in ids)
    print(f"simplify all {len(ids)} mapped models to {budget}: {took:.1f} CPU s (load + collapse), "
          f"{before / 1000:.0f}k -> {total / 1000:.0f}k triangles, cache {size / 2**20:.0f} MiB")


def sheet(budget: int, path: Path) -> None:
    full, lod = furniture_library("catalog", None), furniture_library("catalog", budget)
    layout = SheetLayout(tile_px=SHEET_TILE_PX, backend="gl")
    rows = []
    for category in GOAL_CATEGORIES:
        ids = sorted((e.id for e in full.goals(category)), key=lambda i: -full.mesh(i).num_triangles)
        for model_id in ids[:MODELS_PER_CATEGORY]:
            rows.append(np.concatenate([model_tile(lib.mesh(model_id), layout) for lib in (full, lod)], axis=1))
            print(f"  {model_id}: {full.mesh(model_id).num_triangles} -> {lod.mesh(model_id).num_triangles} triangles")
    while len(rows) % MODELS_PER_CATEGORY:
        rows.append(np.zeros_like(rows[0]))
    grid = np.concatenate([np.concatenate(rows[j::MODELS_PER_CATEGORY], axis=0) for j in range(MODELS_PER_CATEGORY)], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(grid).save(path, quality=JPEG_QUALITY, optimize=True)
    print(f"{path}: each pair full mesh | model_triangles={budget}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=HouseConfig().model_triangles)
    ap.add_argument("--houses", type=int, default=4)
    ap.add_argument("--poses", type=int, default=12)
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=540)
    ap.add_argument("--sheet", type=Path, default=None, help="write the comparison sheet here (jpg)")
    ap.add_argument("--simplify-all", action="store_true", help="time simplifying every mapped model, cold")
    ap.add_argument("--openings-houses", type=int, default=0,
                    help="A/B the houses' doors and windows over this many houses (0: skip)")
    ap.add_argument("--cull-houses", type=int, default=0,
                    help="A/B the culling of the models' closed pieces over this many houses (0: skip)")
    ap.add_argument("--occlusion-houses", type=int, default=0,
                    help="A/B the walls' occlusion culling over this many houses, catalog and primitives (0: skip)")
    args = ap.parse_args()
    if args.simplify_all:
        simplify_all(args.budget)
    if args.sheet is not None:
        sheet(args.budget, args.sheet)
    if args.houses:
        houses(args)
    if args.cull_houses:
        cull_ab(args)
    if args.openings_houses:
        openings_ab(args)
    if args.occlusion_houses:
        occlusion_ab(args)


if __name__ == "__main__":
    main()
