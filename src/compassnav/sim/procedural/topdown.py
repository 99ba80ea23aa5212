"""Top-down map of a procedural house (matplotlib, headless Agg backend).

Shows the navigable grid (light), walls (dark), rooms labelled by kind, furniture
footprints labelled by category (goal categories in colour, distractors grey), goal view
points and, optionally, the agent as an arrow. Used by ``compassnav sim preview`` and for
eyeballing generator changes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from compassnav.sim.types import GOAL_CATEGORIES, Pose

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from compassnav.sim.procedural.house import House

GOAL_COLORS = {
    "chair": "tab:orange", "bed": "tab:purple", "toilet": "tab:cyan",
    "sofa": "tab:red", "potted_plant": "tab:green", "tv_monitor": "tab:blue",
}
DISTRACTOR_COLOR = "0.55"
WALL_COLOR = "0.15"
AGENT_COLOR = "crimson"
AGENT_ARROW = 0.6  # metres
VIEW_POINT_SIZE = 2.0
MAX_VIEW_POINTS_DRAWN = 60  # per object, to keep the map legible


def draw_topdown(house: House, ax: Axes | None = None, pose: Pose | None = None, show_view_points: bool = True) -> Axes:
    """Draw ``house`` on ``ax`` (a new figure if None) and return the axes."""
    import matplotlib

    if ax is None:
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(8, 8))
    from matplotlib.patches import Polygon, Rectangle

    grid = house.navgrid
    h, w = grid.shape
    extent = (grid.origin[0], grid.origin[0] + w * grid.cell_size, grid.origin[1], grid.origin[1] + h * grid.cell_size)
    ax.imshow(np.where(grid.free, 0.93, 0.75), cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent, interpolation="nearest")
    for wall in getattr(house, "walls", ()):  # a scanned (glb) scene has no wall or room records
        x0, y0, x1, y1 = wall.box
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color=WALL_COLOR, lw=0))
    for room in getattr(house, "rooms", ()):
        cx, cy = room.center
        ax.text(cx, cy, room.kind.replace("_", " "), ha="center", va="center", fontsize=9, color="0.3", style="italic", alpha=0.8)
    for obj in house.objects:
        goal = obj.category in GOAL_CATEGORIES
        color = GOAL_COLORS.get(obj.category, DISTRACTOR_COLOR)
        ax.add_patch(Polygon(obj.footprint, closed=True, facecolor=color, edgecolor="black", lw=0.6, alpha=0.85 if goal else 0.5))
        ax.text(obj.position[0], obj.position[1], obj.category.replace("_", " "), ha="center", va="center",
                fontsize=6 if goal else 5, color="black", fontweight="bold" if goal else "normal")
        if show_view_points and goal and len(obj.view_points):
            vp = obj.view_points[:: max(1, len(obj.view_points) // MAX_VIEW_POINTS_DRAWN)]
            ax.scatter(vp[:, 0], vp[:, 1], s=VIEW_POINT_SIZE, color=color, alpha=0.6, lw=0)
    if pose is not None:
        ax.arrow(pose.x, pose.y, AGENT_ARROW * np.cos(pose.yaw), AGENT_ARROW * np.sin(pose.yaw),
                 width=0.08, head_width=0.3, color=AGENT_COLOR, length_includes_head=True, zorder=5)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax
