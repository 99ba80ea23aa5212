"""The 2-D explored map (paper Appendix C.1): observed floor within 2 m is explored.

The APM uses it to tell actions into new territory (e_i = 1) from actions into areas
the agent has already seen up close (e_i = 0), which biases the candidate set towards
exploration. Like VLMNav, the map is a top-down raster at 100 px/m in world
coordinates, and each frame marks, for every traced floor ray, the fan from the agent
out to the ray's free length capped at 2 m (VLMNav draws the same fan as thick lines
per ray). Filling the fan rather than splatting floor pixels leaves no holes at low
resolution and also covers the floor just in front of the agent that the camera cannot
see (nothing there can be unexplored: the agent sees past it). The fan's rays are those
through the bottom edge's columns, traced along their image lines (a level camera:
the columns themselves; :mod:`compassnav.decision.geometry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from compassnav.decision.config import ExploredMapConfig
from compassnav.decision.geometry import (
    bottom_edge_thetas,
    depth_image,
    free_ranges,
    trace_rays,
)
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Camera, Pose

AGENT_DOT_RADIUS_M = 0.12
"""Radius of the agent's dot in :meth:`ExploredMap.to_image`, metres (about the agent's 0.18 m
disc, a little smaller so the heading line stays visible)."""

HEADING_LINE_M = 0.4
"""Length of the heading line drawn from the agent's dot, metres."""

AGENT_DOT_MIN_PX = 2
"""The dot never shrinks below this many pixels on a coarse map."""

EXPLORED_RGB = (160, 160, 160)
BACKGROUND_RGB = (20, 20, 20)
"""Colours of :meth:`ExploredMap.to_image`: explored floor light grey on a near-black rest."""

NAVGRID_MARGIN_M = 1.0
"""Metres :meth:`ExploredMap.for_navgrid` adds on each side of the navigable grid, so the fan
marked from an edge cell stays on the map near the agent (marks beyond the map are clipped)."""


@dataclass
class ExploredMap:
    """Boolean top-down raster: ``explored[row, col]``, row along +y, col along +x.

    Cell (i, j) covers ``origin + (j, i) / px_per_m`` to one cell further, the same
    convention as :class:`~compassnav.sim.navgrid.NavigableGrid`.
    """

    explored: np.ndarray  # (H, W) bool
    origin: tuple[float, float]
    config: ExploredMapConfig = field(default_factory=ExploredMapConfig)

    @property
    def px_per_m(self) -> float:
        return self.config.px_per_m

    @property
    def max_range(self) -> float:
        return self.config.max_range

    @classmethod
    def empty(cls, bounds: tuple[float, float, float, float], config: ExploredMapConfig | None = None) -> ExploredMap:
        """An all-unexplored map covering ``(xmin, ymin, xmax, ymax)`` metres."""
        cfg = config or ExploredMapConfig()
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"explored-map bounds must have positive extent, got {bounds}")
        w = int(math.ceil((xmax - xmin) * cfg.px_per_m))
        h = int(math.ceil((ymax - ymin) * cfg.px_per_m))
        return cls(np.zeros((h, w), dtype=bool), (xmin, ymin), cfg)

    @classmethod
    def for_navgrid(cls, grid: NavigableGrid, config: ExploredMapConfig | None = None,
                    margin: float = NAVGRID_MARGIN_M) -> ExploredMap:
        """A map covering a scene's navigable grid plus ``margin`` metres each side."""
        h, w = grid.shape
        x0, y0 = grid.origin
        bounds = (x0 - margin, y0 - margin, x0 + w * grid.cell_size + margin, y0 + h * grid.cell_size + margin)
        return cls.empty(bounds, config)

    @classmethod
    def around(cls, pose: Pose, size_m: float, config: ExploredMapConfig | None = None) -> ExploredMap:
        """A square map of ``size_m`` metres centred on ``pose``, for a world without a known
        extent (VLMNav: 5000 px = 50 m around the start; the server's
        ``limits.explored_map_size_m``)."""
        half = size_m / 2.0
        return cls.empty((pose.x - half, pose.y - half, pose.x + half, pose.y + half), config)

    # -- geometry ------------------------------------------------------------------------
    def world_to_px(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) world (x, y) -> (N, 2) float (col, row) raster coordinates."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return np.stack([(p[:, 0] - self.origin[0]) * self.px_per_m, (p[:, 1] - self.origin[1]) * self.px_per_m], axis=1)

    def is_explored(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool for (N, 2) world points; points off the map are unexplored."""
        px = np.floor(self.world_to_px(points)).astype(np.int64)
        h, w = self.explored.shape
        inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
        out = np.zeros(len(px), dtype=bool)
        out[inside] = self.explored[px[inside, 1], px[inside, 0]]
        return out

    @property
    def explored_area(self) -> float:
        """Explored area in square metres."""
        return float(self.explored.sum()) / (self.px_per_m * self.px_per_m)

    # -- updates -------------------------------------------------------------------------
    def mark_fan(self, pose: Pose, thetas: np.ndarray, ranges: np.ndarray) -> None:
        """Mark the polygon from the agent through the points at (range_k, theta_k)."""
        thetas = np.asarray(thetas, dtype=np.float64)
        ranges = np.minimum(np.asarray(ranges, dtype=np.float64), self.max_range)
        if len(thetas) == 0:
            return
        order = np.argsort(thetas)
        yaw = pose.yaw + thetas[order]
        pts = np.stack([pose.x + ranges[order] * np.cos(yaw), pose.y + ranges[order] * np.sin(yaw)], axis=1)
        poly = np.vstack([[pose.x, pose.y], pts])
        shift = 4  # sub-pixel vertex precision for fillPoly
        px = np.round(self.world_to_px(poly) * (1 << shift)).astype(np.int32)
        buf = self.explored.view(np.uint8)
        cv2.fillPoly(buf, [px.reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=shift)

    def update(self, depth: np.ndarray, camera: Camera, pose: Pose) -> None:
        """Mark the floor observed in this frame within ``max_range`` as explored.

        NaN / inf / zero depth is treated as no return (never floor). Never raises for bad
        pixel values; raises ValueError only for a depth array of the wrong shape.
        """
        d = depth_image(depth, camera)
        cols = np.unique(np.linspace(0, camera.width - 1, self.config.num_columns).round().astype(np.int64))
        thetas = bottom_edge_thetas(camera, cols)  # the rays through the bottom edge's columns
        cfg = self.config
        ranges = free_ranges(d, camera, trace_rays(camera, thetas), cfg.height_tolerance, cfg.window,
                             cfg.min_navigable).free
        self.mark_fan(pose, thetas, ranges)

    # -- drawing -------------------------------------------------------------------------
    def to_image(self, pose: Pose | None = None, explored_rgb: tuple[int, int, int] = EXPLORED_RGB,
                 background_rgb: tuple[int, int, int] = BACKGROUND_RGB) -> np.ndarray:
        """(H, W, 3) uint8 top-down image, +y up; the agent drawn as a red dot and heading."""
        img = np.empty(self.explored.shape + (3,), dtype=np.uint8)
        img[...] = np.asarray(background_rgb, dtype=np.uint8)
        img[self.explored] = np.asarray(explored_rgb, dtype=np.uint8)
        if pose is not None:
            c = self.world_to_px([[pose.x, pose.y]])[0]
            tip = self.world_to_px([[pose.x + HEADING_LINE_M * math.cos(pose.yaw),
                                     pose.y + HEADING_LINE_M * math.sin(pose.yaw)]])[0]
            r = max(AGENT_DOT_MIN_PX, int(round(AGENT_DOT_RADIUS_M * self.px_per_m)))
            cv2.circle(img, (int(c[0]), int(c[1])), r, (255, 0, 0), -1)
            cv2.line(img, (int(c[0]), int(c[1])), (int(tip[0]), int(tip[1])), (255, 0, 0), max(1, r // 2))
        return np.ascontiguousarray(img[::-1])
