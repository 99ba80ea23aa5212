"""Goal view points: navigable cells near an object from which the object can be seen.

habitat's ObjectNav view points are navigable positions within the success distance of
the object from which it is visible. Here visibility is a 2-D line of sight at camera
height over a "sight" grid: walls, plus furniture that is opaque at camera height
(shelves, wardrobes, fridges, TVs), block; low furniture (tables, beds, sofas) does not,
because the camera at 0.88 m looks over it. Rays are marched outward from a few points
on the object's footprint; the cells they reach before being blocked, that are
navigable and within the radius of the footprint, are the view points.
"""

from __future__ import annotations

import math

import numpy as np

RAY_COUNT = 144  # directions per footprint sample point (2.5 degrees apart)
RAY_STEP_CELLS = 0.7  # march step, in cells: below one cell so no cell is skipped
SAMPLE_INSET = 0.25  # footprint sample points sit this fraction inside the edges


def _footprint_samples(box: tuple[float, float, float, float]) -> np.ndarray:
    """Centre plus the four edge midpoints (slightly inside) of an axis-aligned box."""
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hx, hy = (x1 - x0) / 2 * (1 - SAMPLE_INSET), (y1 - y0) / 2 * (1 - SAMPLE_INSET)
    return np.array([[cx, cy], [cx - hx, cy], [cx + hx, cy], [cx, cy - hy], [cx, cy + hy]])


def box_distance(points: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Euclidean distance from (N, 2) points to an axis-aligned box (0 inside)."""
    x0, y0, x1, y1 = box
    dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


def view_points(
    box: tuple[float, float, float, float],
    object_id: int,
    navigable: np.ndarray,
    sight: np.ndarray,
    origin: tuple[float, float],
    cell: float,
    radius: float,
    max_points: int,
) -> np.ndarray:
    """(N, 2) world positions of the object's view points (N <= ``max_points``).

    ``sight`` is an int grid: 0 = see-through, -1 = wall, k > 0 = opaque object k (the
    object's own cells never block its rays). ``navigable`` is the agent's free grid.
    """
    h, w = navigable.shape
    ox, oy = origin
    samples = _footprint_samples(box)
    half_diag = math.hypot(box[2] - box[0], box[3] - box[1]) / 2
    reach = radius + half_diag + cell
    step = RAY_STEP_CELLS * cell
    ts = np.arange(0.0, reach, step)
    ang = np.linspace(0.0, 2 * math.pi, RAY_COUNT, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pts = samples[:, None, None, :] + ts[None, None, :, None] * dirs[None, :, None, :]  # (S, R, T, 2)
    cols = np.floor((pts[..., 0] - ox) / cell).astype(np.int64)
    rows = np.floor((pts[..., 1] - oy) / cell).astype(np.int64)
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    rows_c, cols_c = np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)
    s = sight[rows_c, cols_c]
    blocked = ((s != 0) & (s != object_id)) | ~inside
    reached = ~np.logical_or.accumulate(blocked, axis=2)
    # reachable cells that are navigable and close enough to the footprint
    hit = np.zeros((h, w), dtype=bool)
    hit[rows_c[reached], cols_c[reached]] = True
    r_u, c_u = np.nonzero(hit & navigable)
    centres = np.stack([ox + (c_u + 0.5) * cell, oy + (r_u + 0.5) * cell], axis=1)
    centres = centres[box_distance(centres, box) <= radius]
    if len(centres) > max_points:  # even subsample in a fixed (row-major) order
        centres = centres[np.linspace(0, len(centres) - 1, max_points).round().astype(np.int64)]
    return centres
