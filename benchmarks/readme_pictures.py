"""The README's pictures (issue 19, item 8), from houses furnished from the Sweet Home 3D
catalog (``--furniture catalog``; ``primitives`` gives the procedural houses' pictures):

- ``docs/decision-views.jpg``: what the model sees at the first decision of val episode 0
  (``compassnav decide``), the two view profiles side by side (left ``compassnav`` at
  960x540, right ``habitat-objectnav`` at 640x480 scaled to the same height);
- ``docs/img/goal-gallery.jpg``: the six goal categories, the first ``--per-category``
  instances of each in the val houses, in order (no picking), each seen from its farthest
  goal view point in habitat's ObjectNav view and cropped around its instance mask as
  ``bench_realism.py`` crops it (the square moved inside the frame where it fits);
- ``docs/img/ATTRIBUTION.md``: the credits of the models of the houses both pictures were
  drawn in (CC BY models must keep their credit wherever the images are published).

    python benchmarks/readme_pictures.py [--furniture catalog] [--out docs]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

import numpy as np  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_realism import crop_square, farthest_pose, goal_instances, square_box  # noqa: E402
from compassnav.cli.decide import decide  # noqa: E402
from compassnav.config import load_config  # noqa: E402
from compassnav.sim.assets.credits import attribution_markdown, credits_record, scene_models  # noqa: E402
from compassnav.sim.assets.source import asset_source_record  # noqa: E402
from compassnav.sim.config import HouseConfig, SimConfig  # noqa: E402
from compassnav.sim.procedural.simulator import ProceduralSimulator  # noqa: E402
from compassnav.sim.types import GOAL_CATEGORIES  # noqa: E402

GAP = 12  # px between panels
HEIGHT = 540  # the decision picture's height
TILE = 200  # gallery tile, px
MIN_PIXELS = 400  # an instance with fewer visible pixels at its view point is skipped (hidden)
JPEG_QUALITY = 88


def decision_views(furniture: str, out: Path) -> Path:
    panels = []
    with tempfile.TemporaryDirectory() as d:
        for profile, extra in (("compassnav", ["camera.res_factor=2"]), ("habitat-objectnav", [])):
            folder = Path(d) / profile
            decide(split="val", episode="0", steps=1, out=folder, json_out=False, seed=0, task="objectnav",
                   episodes_file=None, config=None, override=[f"profile={profile}", f"house.furniture={furniture}", *extra])
            im = Image.open(folder / "step_000.png").convert("RGB")
            panels.append(im.resize((round(im.width * HEIGHT / im.height), HEIGHT), Image.LANCZOS))
    width = sum(p.width for p in panels) + GAP * (len(panels) - 1)
    sheet = Image.new("RGB", (width, HEIGHT), (255, 255, 255))
    x = 0
    for p in panels:
        sheet.paste(p, (x, 0))
        x += p.width + GAP
    out.mkdir(parents=True, exist_ok=True)
    path = out / "decision-views.jpg"
    sheet.save(path, quality=JPEG_QUALITY, optimize=True)
    return path


def inside(box: tuple[int, int, int, int], h: int, w: int) -> tuple[int, int, int, int]:
    """``box`` (a square) moved inside an (h, w) frame where it fits, else unchanged."""
    x0, y0, x1, y1 = box
    side = x1 - x0
    if side > min(h, w):
        return box
    dx = min(max(0, -x0), w - x1) if x0 < 0 else -max(0, x1 - w)
    dy = min(max(0, -y0), h - y1) if y0 < 0 else -max(0, y1 - h)
    return x0 + dx, y0 + dy, x1 + dx, y1 + dy


def goal_gallery(furniture: str, per_category: int, out: Path, max_scenes: int = 40) -> tuple[Path, set[str]]:
    """The gallery and the catalog models of the scenes it (and val scene 0, the decision
    picture's) shows."""
    cfg = load_config(SimConfig, None, ["profile=habitat-objectnav", f"house.furniture={furniture}"])
    found: dict[str, list[np.ndarray]] = {c: [] for c in GOAL_CATEGORIES}
    models: set[str] = set()
    with ProceduralSimulator(cfg) as sim:
        for k, sid in enumerate(list(sim.scenes("val"))[:max_scenes]):
            if all(len(v) >= per_category for v in found.values()):
                break
            sim.load_scene(sid)
            shown = k == 0  # val episode 0 (the decision picture) is in scene 0
            for obj in goal_instances(sim.objects):
                if len(found[obj.category]) >= per_category:
                    continue
                pose, _ = farthest_pose(obj)
                obs = sim.render_at(pose)
                mask = obs.instance == obj.id
                box = square_box(mask) if mask.sum() >= MIN_PIXELS else None
                if box is not None:
                    found[obj.category].append(crop_square(obs.rgb, inside(box, *mask.shape), size=TILE))
                    shown = True
            if shown:
                models.update(scene_models(sim, sid))
    label_h = 22
    cols = len(GOAL_CATEGORIES)
    sheet = Image.new("RGB", (cols * TILE + (cols - 1) * 4, label_h + per_category * (TILE + 4)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for c, category in enumerate(GOAL_CATEGORIES):
        x = c * (TILE + 4)
        draw.text((x + 4, 4), category.replace("_", " "), fill=(0, 0, 0))
        for r, crop in enumerate(found[category]):
            sheet.paste(Image.fromarray(crop), (x, label_h + r * (TILE + 4)))
    path = out / "img" / "goal-gallery.jpg"
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path, quality=JPEG_QUALITY, optimize=True)
    return path, models


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--furniture", choices=("catalog", "primitives", "auto"), default="catalog")
    ap.add_argument("--per-category", type=int, default=2, help="gallery rows: instances per category")
    ap.add_argument("--out", type=Path, default=Path("docs"), help="folder of decision-views.jpg (and img/)")
    args = ap.parse_args()
    gallery, models = goal_gallery(args.furniture, args.per_category, args.out)
    credits = args.out / "img" / "ATTRIBUTION.md"
    record = credits_record(asset_source_record(args.furniture, HouseConfig().model_triangles), models)
    credits.write_text(attribution_markdown(record).replace(
        "# Attribution", "# Attribution of the README's pictures", 1), encoding="utf-8")
    print(f"{credits}: {len(record['models'])} models")
    for path in (decision_views(args.furniture, args.out), gallery):
        print(f"{path}: {Image.open(path).size[0]}x{Image.open(path).size[1]}, {path.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
