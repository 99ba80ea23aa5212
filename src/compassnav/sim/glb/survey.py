"""What a scene dir holds, for ``compassnav sim scenes --scene-dir DIR``: every scene folder
under every split, read and analysed, or the reason it could not be (a bad scene is skipped
and counted, never fatal)."""

from __future__ import annotations

import resource
import time
from dataclasses import dataclass
from pathlib import Path

from compassnav.sim.config import SimConfig
from compassnav.sim.glb.scene import GlbSceneError
from compassnav.sim.glb.simulator import list_scenes, load_glb_house, scene_folder
from compassnav.sim.types import GOAL_CATEGORIES


@dataclass
class SceneReport:
    scene_id: str
    ok: bool
    detail: str


def survey(scene_dir: str | Path, config: SimConfig | None = None, *, analyse: bool = True) -> list[SceneReport]:
    root = Path(scene_dir)
    if not root.is_dir():
        raise ValueError(f"--scene-dir {str(root)!r} is not a folder")
    config = (config or SimConfig()).model_copy(update={"scene_dir": str(root)})
    out = []
    for split_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        try:
            ids = list_scenes(root, split_dir.name)
        except ValueError:
            continue
        for sid in ids:
            t0 = time.perf_counter()
            try:
                if not analyse:
                    from compassnav.sim.glb.scene import scene_files  # noqa: PLC0415

                    scene_files(scene_folder(config, sid))
                    out.append(SceneReport(sid, True, "files present"))
                    continue
                house = load_glb_house(scene_folder(config, sid), config, sid)
            except GlbSceneError as exc:
                out.append(SceneReport(sid, False, str(exc)))
                continue
            goals = {c: sum(1 for o in house.objects if o.category == c and len(o.view_points)) for c in GOAL_CATEGORIES}
            area = float(house.navgrid.free.sum()) * config.grid_cell**2
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            goal_text = ", ".join(f"{c} {n}" for c, n in goals.items() if n) or "none"
            detail = (f"{house.mesh.num_triangles} triangles, {len(house.objects)} objects, navigable {area:.1f} m2 "
                      f"on the floor at {house.level:.2f} m, goals with view points: {goal_text}; "
                      f"{time.perf_counter() - t0:.1f} s, peak RSS {rss:.0f} MiB")
            if house.notes:
                detail += "; " + "; ".join(house.notes)
            out.append(SceneReport(sid, True, detail))
    return out
