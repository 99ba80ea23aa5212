"""The ``compassnav sim preview`` panel: what the agent sees and where it is."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import ndimage

from compassnav.sim.config import SimConfig
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.types import Observation, Pose

PREVIEW_YAWS = 12  # candidate headings tried at the preview position
PANEL_DPI = 110


def preview_pose(sim, scene: str) -> Pose:
    """A pose that shows the house well: the most open free cell, facing the heading that
    sees the most distinct objects (ties broken by the mean depth)."""
    house = sim.load_house(scene)
    grid = house.navgrid
    clearance = ndimage.distance_transform_edt(grid.free)
    row, col = np.unravel_index(int(np.argmax(clearance)), clearance.shape)
    x, y = grid.cell_to_world(np.array([[row, col]]))[0]
    sim.reset_to(scene, Pose(float(x), float(y), 0.0))
    best, best_score = Pose(float(x), float(y), 0.0), (-1, -1.0)
    for k in range(PREVIEW_YAWS):
        pose = Pose(float(x), float(y), -math.pi + 2 * math.pi * k / PREVIEW_YAWS)
        obs = sim.render_at(pose)
        score = (len(np.unique(obs.instance)), float(obs.depth.mean()))
        if score > best_score:
            best, best_score = pose, score
    return best


def instance_colors(instance: np.ndarray) -> np.ndarray:
    """A stable pseudo-colour per instance id (structure = dark grey)."""
    ids = instance.astype(np.int64)
    rgb = np.stack([(ids * 73) % 255, (ids * 151) % 255, (ids * 199) % 255], axis=-1).astype(np.uint8)
    rgb[ids == 0] = 40
    return rgb


def draw_panel(obs: Observation, house, out: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from compassnav.sim.procedural.topdown import draw_topdown

    fig, axes = plt.subplots(2, 2, figsize=(13, 10))
    axes[0, 0].imshow(obs.rgb)
    axes[0, 0].set_title("RGB")
    im = axes[0, 1].imshow(obs.depth, cmap="viridis")
    axes[0, 1].set_title("depth (m)")
    fig.colorbar(im, ax=axes[0, 1], fraction=0.046)
    axes[1, 0].imshow(instance_colors(obs.instance))
    by_id = {o.id: o.category for o in house.objects}
    for oid in np.unique(obs.instance):
        if oid == 0 or oid not in by_id:
            continue
        rows, cols = np.nonzero(obs.instance == oid)
        axes[1, 0].text(cols.mean(), rows.mean(), by_id[oid].replace("_", " "), color="white", fontsize=8, ha="center",
                        bbox={"facecolor": "black", "alpha": 0.5, "pad": 1})
    axes[1, 0].set_title("instances")
    for ax in axes.flat[:3]:
        ax.set_axis_off()
    draw_topdown(house, ax=axes[1, 1], pose=obs.pose)
    axes[1, 1].set_title("top-down")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=PANEL_DPI)
    plt.close(fig)
    return out


def render_preview(split: str, index: int, out: Path, config: SimConfig | None = None) -> Path:
    """Render the preview panel of scene ``index`` of ``split`` to ``out`` (PNG): an embedded
    house, or with ``backend=glb`` the ``index``-th scene folder of ``scene_dir/split``."""
    from compassnav.sim.factory import make_simulator

    config = config or SimConfig()
    with make_simulator(config) as sim:
        if config.backend == "procedural":
            scene = scene_id(split, index)
        else:
            found = sim.scenes(split)
            if not 0 <= index < len(found):
                raise ValueError(f"--seed {index}: {config.scene_dir}/{split} holds {len(found)} scene(s)")
            scene = found[index]
        pose = preview_pose(sim, scene)
        obs = sim.render_at(pose)
        house = sim.load_house(scene)
        rooms = f"{len(house.rooms)} rooms, " if hasattr(house, "rooms") else ""
        title = f"{scene}: {rooms}{len(house.objects)} objects, {house.mesh.num_triangles} triangles"
        return draw_panel(obs, house, Path(out), title)
