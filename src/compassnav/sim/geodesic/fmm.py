"""Multi-source fast marching: the guide field of a goal set on the navigable grid.

Why fast marching, second order: it solves the eikonal equation |grad d| = 1, so its paths
are not bound to the 4/8/16 grid directions that give graph search its 2-10% bias; its error
halves with the cell size (0.9% mean at 5 cm, ``benchmarks/bench_geodesic.py``). One field
is ~30 ms on a 500x500 grid, against seconds of per-query A* per episode
(``benchmarks/bench_oracle.py``).

Why the seeding trick: an fmm front that starts at cell centres puts the zero level set up
to half a cell away from the true goal point. Instead, ``phi`` near the goals is the
straight-line distance to the nearest goal point minus ``SEED_RADIUS_CELLS`` cells, so the
zero level set is a circle of that radius around each goal, placed at sub-cell precision;
the radius is then added back to the marched distance. Outside the narrow seed band only
the sign of ``phi`` matters to fmm, so it is set to a constant.
"""

from __future__ import annotations

import numpy as np
import skfmm

from compassnav.sim.geodesic.keys import as_points
from compassnav.sim.geodesic.params import FMM_ORDER, SEED_BAND_CELLS, SEED_RADIUS_CELLS
from compassnav.sim.navgrid import NavigableGrid


def seed_phi(grid: NavigableGrid, goal_points: np.ndarray) -> np.ndarray:
    """phi = (distance to nearest goal point) - seed radius near goals, +band elsewhere."""
    goal_points = as_points(goal_points)
    cell = grid.cell_size
    h, w = grid.shape
    radius = SEED_RADIUS_CELLS * cell
    far = (SEED_BAND_CELLS + 1) * cell
    phi = np.full((h, w), far, dtype=np.float64)
    if len(goal_points) == 0:
        return phi
    # Continuous (row, col) coordinates of the goals in cell-centre units.
    gc = (goal_points[:, 0] - grid.origin[0]) / cell - 0.5
    gr = (goal_points[:, 1] - grid.origin[1]) / cell - 0.5
    base_r = np.round(gr).astype(np.int64)
    base_c = np.round(gc).astype(np.int64)
    offs = np.arange(-SEED_BAND_CELLS, SEED_BAND_CELLS + 1)
    dr, dc = np.meshgrid(offs, offs, indexing="ij")
    rows = (base_r[:, None] + dr.ravel()[None, :]).ravel()
    cols = (base_c[:, None] + dc.ravel()[None, :]).ravel()
    dist = np.hypot(
        (rows - np.repeat(gr, dr.size)) * cell,
        (cols - np.repeat(gc, dc.size)) * cell,
    )
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    np.minimum.at(phi, (rows[ok], cols[ok]), dist[ok] - radius)
    return phi


def march(grid: NavigableGrid, goal_points: np.ndarray) -> np.ndarray:
    """(H, W) fast-marching metres from every free cell centre to the nearest of the (N, 2)
    ``goal_points`` (``inf``: blocked or unreachable)."""
    goal_points = as_points(goal_points)
    free = np.asarray(grid.free, dtype=bool)
    values = np.full(free.shape, np.inf, dtype=np.float64)
    phi = seed_phi(grid, goal_points)
    seeded = free & (phi < 0.0)
    if not seeded.any():
        return values  # no goal reaches free space: everything is unreachable
    if seeded.sum() == free.sum():
        # Every free cell is inside a seed circle: no front to march, phi is exact.
        values[free] = phi[free] + SEED_RADIUS_CELLS * grid.cell_size
        return values
    masked = np.ma.MaskedArray(phi, mask=~free)
    marched = skfmm.distance(masked, dx=grid.cell_size, order=FMM_ORDER)
    reached = free & ~np.ma.getmaskarray(marched)
    data = np.ma.getdata(marched)
    # Inside the seed circles fmm returns the negative distance to the circle; adding the
    # radius back turns both sides into distance-to-goal-point.
    values[reached] = data[reached] + SEED_RADIUS_CELLS * grid.cell_size
    np.maximum(values, 0.0, out=values)
    return values

