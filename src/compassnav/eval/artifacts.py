"""Per-episode pictures: a top-down trajectory map (matplotlib) and an animated GIF.

The map shows the navigable floor, the goal instances' footprints and their view points,
the start, the path through the decision poses, where the Stop Agent said "stop", the end,
and the outcome in the title. The GIF strings the annotated frames (chosen arrow in green)
with Pillow's GIF writer (no video codec needed; browsers play it as an image). matplotlib
is imported here only, when a map is drawn.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Episode, SceneObject

MAP_FILE = "map.png"
VIDEO_FILE = "episode.gif"
MAP_DPI = 100
MAP_INCHES = (6.5, 5.0)
MAP_MARGIN_M = 1.0  # metres of floor shown around the path and goals


def write_gif(frames: list[np.ndarray], path: Path, fps: float) -> Path | None:
    if not frames:
        return None
    h, w = frames[0].shape[:2]
    imgs = [Image.fromarray(f) if f.shape[:2] == (h, w) else Image.fromarray(f).resize((w, h)) for f in frames]
    imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
    return path


def write_map(path: Path, grid: NavigableGrid, episode: Episode, objects: list[SceneObject],
              steps: list[dict[str, Any]], final: list[float], outcome: str) -> Path:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    poses = np.array([s["pose"][:2] for s in steps] + [final[:2]], dtype=np.float64).reshape(-1, 2)
    goals = [o for o in objects if o.id in set(episode.goal_object_ids)]
    vp = np.asarray(episode.goal_view_points, dtype=np.float64).reshape(-1, 2)
    pts = np.vstack([poses, vp, *[o.footprint for o in goals], [[episode.start.x, episode.start.y]]])
    lo, hi = pts.min(axis=0) - MAP_MARGIN_M, pts.max(axis=0) + MAP_MARGIN_M
    h, w = grid.free.shape
    extent = (grid.origin[0], grid.origin[0] + w * grid.cell_size, grid.origin[1], grid.origin[1] + h * grid.cell_size)
    fig, ax = plt.subplots(figsize=MAP_INCHES, dpi=MAP_DPI)
    try:
        ax.imshow(grid.free, origin="lower", extent=extent, cmap="Greys_r", vmin=-0.6, vmax=1.2, interpolation="nearest")
        ax.scatter(vp[:, 0], vp[:, 1], s=2, c="#f4a261", alpha=0.5, label="view points")
        for o in goals:
            fp = np.vstack([o.footprint, o.footprint[:1]])
            ax.fill(fp[:, 0], fp[:, 1], color="#e76f51", alpha=0.8)
        ax.plot(poses[:, 0], poses[:, 1], "-", color="#264653", lw=1.5, label="path")
        ax.scatter(poses[:-1, 0], poses[:-1, 1], s=10, c="#2a9d8f", zorder=3, label="decisions")
        said = np.array([s["pose"][:2] for s in steps if s.get("stop")], dtype=np.float64).reshape(-1, 2)
        if len(said):
            ax.scatter(said[:, 0], said[:, 1], s=40, marker="s", facecolors="none", edgecolors="#9b2226", label="stop said")
        ax.scatter([episode.start.x], [episode.start.y], s=60, marker="^", c="#1d3557", zorder=4, label="start")
        ax.scatter([final[0]], [final[1]], s=80, marker="*", c="#ffb703", edgecolors="k", zorder=4, label="end")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"{episode.episode_id} ({episode.goal_category}): {outcome}", fontsize=9)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.8)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path
