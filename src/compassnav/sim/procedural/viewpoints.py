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
from functools import lru_cache

import numpy as np
from scipy import ndimage

RAY_COUNT = 144  # directions per footprint sample point (2.5 degrees apart)
RAY_STEP_CELLS = 0.7  # march step, in cells: below one cell so no cell is skipped
SMALL_OBJECT = 0.6  # metres: objects no larger than this cast rays from their centre only
SAMPLE_INSET = 0.25
_SQUARE = np.ones((3, 3), dtype=bool)  # footprint sample points sit this fraction inside the edges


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


@lru_cache(maxsize=16)
def _ray_offsets(reach_cells: float) -> np.ndarray:
    """(R, T, 2) ray sample offsets in cell units (x, y), shared by all objects."""
    ts = np.arange(0.0, reach_cells, RAY_STEP_CELLS)
    ang = np.linspace(0.0, 2 * math.pi, RAY_COUNT, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return (ts[None, :, None] * dirs[:, None, :]).astype(np.float32)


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
    Work happens on a patch around the object, so the cost does not grow with the house.
    """
    h, w = navigable.shape
    ox, oy = origin
    samples = _footprint_samples(box)
    if max(box[2] - box[0], box[3] - box[1]) <= SMALL_OBJECT:
        samples = samples[:1]
    half_diag = math.hypot(box[2] - box[0], box[3] - box[1]) / 2
    reach = radius + half_diag + cell
    # patch of the grid that any ray can reach (one cell of margin counts as blocked)
    c0 = max(int((box[0] - reach - ox) / cell) - 1, 0)
    r0 = max(int((box[1] - reach - oy) / cell) - 1, 0)
    c1 = min(int((box[2] + reach - ox) / cell) + 2, w)
    r1 = min(int((box[3] + reach - oy) / cell) + 2, h)
    ph, pw = r1 - r0, c1 - c0
    patch_sight = sight[r0:r1, c0:c1]
    # walls grow by one cell so rays cannot slip diagonally through a wall's corner cells
    walls = ndimage.binary_dilation(patch_sight == -1, structure=_SQUARE)
    opaque = (walls | ((patch_sight > 0) & (patch_sight != object_id))).ravel()
    start = ((samples - (ox, oy)) / cell - (c0, r0)).astype(np.float32)  # (S, 2) in patch cells
    pts = start[:, None, None, :] + _ray_offsets(reach / cell)[None]  # (S, R, T, 2)
    cols = np.floor(pts[..., 0]).astype(np.int32)
    rows = np.floor(pts[..., 1]).astype(np.int32)
    inside = (rows >= 0) & (rows < ph) & (cols >= 0) & (cols < pw)
    flat = np.where(inside, rows * pw + cols, 0)
    blocked = opaque[flat] | ~inside
    reached = ~np.logical_or.accumulate(blocked, axis=2)
    hit = np.zeros(ph * pw, dtype=bool)
    hit[flat[reached]] = True
    r_u, c_u = np.nonzero(hit.reshape(ph, pw) & navigable[r0:r1, c0:c1])
    centres = np.stack([ox + (c_u + c0 + 0.5) * cell, oy + (r_u + r0 + 0.5) * cell], axis=1)
    centres = centres[box_distance(centres, box) <= radius]
    return thin(centres, cell, max_points)


def thin(centres: np.ndarray, cell: float, max_points: int) -> np.ndarray:
    """At most ``max_points`` of the view points (cell centres): those on the coarsest-needed
    lattice of every ``stride``-th cell, counted from the world's origin, the smallest stride
    that keeps few enough.

    Why a world lattice, not every k-th point of a list: two builders of the same house
    (the procedural grid, a mesh import's, whose frames differ by whole cells) whose view
    points differ by a cell at an edge keep the same points everywhere else, so their
    geodesic labels agree to that cell; a list's subsample shifts all along it."""
    if len(centres) <= max_points:
        return centres
    index = np.round(centres / cell - 0.5).astype(np.int64)  # world cell indices
    stride = 2
    keep = np.all(index % stride == 0, axis=1)
    while keep.sum() > max_points:
        stride += 1
        keep = np.all(index % stride == 0, axis=1)
    if not keep.any():  # a thin line of view points the lattice misses: its middle one
        return centres[len(centres) // 2 : len(centres) // 2 + 1]
    return centres[keep]
