"""A goal set's geodesic distance field: exact lookups on the free-cell polygon, guided by fmm.

A :class:`DistanceField` holds, for every free cell centre of a :class:`NavigableGrid`, the
fast-marching distance (:mod:`.fmm`) to the nearest point of a goal set (for ObjectNav: every
view point of every instance of the goal category), and answers any number of queries. One
field per goal set, not per-query A*, is what makes the oracle annotator cheap.

Why the fmm field is only a guide: fast marching runs long. Against the exact shortest path
through the free cells its values were biased long (an outside check of the oracle's labels:
+1.3% on average, 83% of candidates too long, 12-17% just outside the near-goal zone, 2 of
243 optimal labels flipped), because bilinear reads overshoot the cone tips around goal
points and obstacle corners and the front's error grows past each corner. So lookups are
*exact* on the free-cell geometry (:mod:`.kernels`, :mod:`.geometry`):

* In the free-cell polygon the shortest path from a point is a straight segment to its first
  *anchor* (a goal point, or a place where paths bend: reflex corners, pinch points where two
  full squares touch only at a centre, corridor centres), then the shortest path from that
  anchor. So ``d(q) = min over anchors a visible from q of |q - a| + D(a)``: the first
  visible anchor in ascending order of ``|q - a| + D(a)`` is exact.
* Anchor distances ``D`` are exact too: goal points have 0, corners get a Dijkstra over the
  corner visibility graph (built once per grid and cached), started from the goals each
  corner sees.
* The fmm value ``F`` says where to look: anchors whose key is far below ``F`` cannot be
  visible (a visible anchor's key is at least ``d``), so only anchors with a key within
  ``GUIDE_REL_MARGIN`` / ``GUIDE_ABS_MARGIN_CELLS`` of ``F`` are tested. That keeps a field
  plus ~2,500 lookups in the tens of milliseconds. Every answer is the length of a real
  path, so a guide that is off by more than the margin can only make it longer, never
  shorter; points the exact step cannot place (no domain point within
  ``SNAP_NEIGHBOURHOOD_CELLS``, or no visible anchor in the band) keep the fmm value.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from compassnav.sim.geodesic.fmm import march
from compassnav.sim.geodesic.geometry import grid_geometry
from compassnav.sim.geodesic.kernels import dijkstra_dense, first_visible, snap_into
from compassnav.sim.geodesic.keys import as_points
from compassnav.sim.geodesic.params import (
    GUIDE_ABS_MARGIN_CELLS,
    GUIDE_REL_MARGIN,
    NEAR_GOAL_CELLS,
    SNAP_NEIGHBOURHOOD_CELLS,
    VISIBILITY_TOLERANCE_CELLS,
)
from compassnav.sim.navgrid import NavigableGrid


class DistanceField:
    """Geodesic distance from any point of the free-cell polygon to the nearest goal point.

    ``values[i, j]`` is the fast-marching field at the cell centres (metres; ``inf`` for
    blocked or unreachable cells): the guide of :meth:`lookup`, and what ``reachable`` reads.
    :meth:`lookup` itself is exact on the free-cell polygon (this module's docstring). Goal points
    outside free space still seed the field where their seed circle reaches free cells, and
    are moved onto the polygon (plus that step) when it is within ``SNAP_NEIGHBOURHOOD_CELLS``;
    goal points farther from free space are ignored.
    """

    def __init__(self, grid: NavigableGrid, goal_points: np.ndarray) -> None:
        self.grid = grid
        self.goal_points = as_points(goal_points)
        self.values = march(grid, self.goal_points)
        self._goal_tree = cKDTree(self.goal_points) if len(self.goal_points) else None
        self.geometry = grid_geometry(grid)
        self._anchor_x, self._anchor_y, self._anchor_d = self._anchors()

    # -- exact anchors -------------------------------------------------------------------
    def _lattice(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World (N, 2) -> lattice x (continuous column), y (continuous row)."""
        cell = self.grid.cell_size
        return (
            (p[:, 0] - self.grid.origin[0]) / cell - 0.5,
            (p[:, 1] - self.grid.origin[1]) / cell - 0.5,
        )

    def _world(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        cell = self.grid.cell_size
        return np.stack(
            [self.grid.origin[0] + (x + 0.5) * cell, self.grid.origin[1] + (y + 0.5) * cell], axis=1
        )

    def _anchors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lattice x, y and exact distance (cells) of every goal point and reachable corner."""
        geo = self.geometry
        empty = np.zeros(0, dtype=np.float64)
        if len(self.goal_points) == 0:
            return empty, empty, empty
        goals = self.goal_points[np.isfinite(self.goal_points).all(axis=1)]
        if len(goals) == 0:
            return empty, empty, empty
        gx, gy = self._lattice(np.unique(goals, axis=0))
        gx, gy, gd = snap_into(
            geo.full, geo.free, gx, gy, SNAP_NEIGHBOURHOOD_CELLS, VISIBILITY_TOLERANCE_CELLS
        )
        keep = np.isfinite(gd)
        gx, gy, gd = gx[keep], gy[keep], gd[keep]
        if len(geo.corner_x) == 0:
            return gx, gy, gd
        rows, cols = geo.corner_cells.T
        guide = self.values[rows, cols] / self.grid.cell_size
        d0 = first_visible(
            geo.full, geo.free, geo.corner_x, geo.corner_y, guide, gx, gy, gd,
            GUIDE_REL_MARGIN, GUIDE_ABS_MARGIN_CELLS, VISIBILITY_TOLERANCE_CELLS,
        )  # fmt: skip
        d0 = np.where(np.isnan(d0), np.inf, d0)  # no goal in sight: reached through corners
        dc = dijkstra_dense(d0, geo.corner_vis, geo.corner_x, geo.corner_y)
        fin = np.isfinite(dc)
        return (
            np.concatenate([gx, geo.corner_x[fin]]),
            np.concatenate([gy, geo.corner_y[fin]]),
            np.concatenate([gd, dc[fin]]),
        )

    # -- queries -------------------------------------------------------------------------
    def lookup(self, points: np.ndarray) -> np.ndarray:
        """(N,) geodesic metres at continuous (N, 2) world points; ``inf`` if unreachable.

        Exact on the free-cell polygon: the first visible anchor (goal point or corner) in
        ascending ``|q - a| + D(a)``, among those within the band around the fmm guide. A
        point off the polygon (in the outer half of a boundary cell, or in a blocked cell
        grazing the margin) first steps to the nearest polygon point within
        ``SNAP_NEIGHBOURHOOD_CELLS`` and adds that step. Points the exact step cannot place
        keep the fmm value (:meth:`fmm_lookup`); unreachable points are ``inf``.
        """
        p = as_points(points)
        n = len(p)
        out = np.full(n, np.inf, dtype=np.float64)
        if n == 0:
            return out
        done = np.zeros(n, dtype=bool)
        h, w = self.grid.shape
        finite = np.isfinite(p).all(axis=1)
        x, y = self._lattice(np.where(finite[:, None], p, 0.0))
        near = finite & (x > -1.0) & (x < w) & (y > -1.0) & (y < h)
        idx = np.nonzero(near)[0]
        if len(idx) and len(self._anchor_x):
            geo = self.geometry
            sx, sy, step = snap_into(
                geo.full, geo.free, x[idx], y[idx], SNAP_NEIGHBOURHOOD_CELLS, VISIBILITY_TOLERANCE_CELLS
            )
            ok = np.isfinite(step)
            idx, sx, sy, step = idx[ok], sx[ok], sy[ok], step[ok]
            guide = self.fmm_lookup(self._world(sx, sy)) / self.grid.cell_size
            exact = first_visible(
                geo.full, geo.free, sx, sy, guide, self._anchor_x, self._anchor_y, self._anchor_d,
                GUIDE_REL_MARGIN, GUIDE_ABS_MARGIN_CELLS, VISIBILITY_TOLERANCE_CELLS,
            )  # fmt: skip
            got = np.isfinite(exact)
            out[idx[got]] = (exact[got] + step[got]) * self.grid.cell_size
            done[idx[got]] = True
        if not done.all():
            out[~done] = self.fmm_lookup(p[~done])
        return out

    def fmm_lookup(self, points: np.ndarray) -> np.ndarray:
        """(N,) the fast-marching field read at continuous points (the guide of :meth:`lookup`).

        Bilinear interpolation between the four surrounding cell centres, renormalised over
        the finite ones so a point next to an obstacle never mixes in ``inf``. A point in a
        blocked cell takes the best free cell within ``SNAP_NEIGHBOURHOOD_CELLS`` (its value
        plus the straight step to that cell centre), else ``inf``; so does a free cell whose
        own value is unreachable. Points outside the grid are ``inf``.
        """
        p = as_points(points)
        n = len(p)
        out = np.full(n, np.inf, dtype=np.float64)
        if n == 0:
            return out
        grid = self.grid
        cell = grid.cell_size
        vals = self.values
        h, w = vals.shape
        finite = np.isfinite(p).all(axis=1)  # NaN / inf queries are simply unreachable
        p = np.where(finite[:, None], p, 0.0)
        u = (p[:, 0] - grid.origin[0]) / cell - 0.5  # continuous col
        v = (p[:, 1] - grid.origin[1]) / cell - 0.5  # continuous row
        own_c = np.floor(u + 0.5).astype(np.int64)
        own_r = np.floor(v + 0.5).astype(np.int64)
        inside = finite & (own_r >= 0) & (own_r < h) & (own_c >= 0) & (own_c < w)
        own_val = np.full(n, np.inf)
        own_val[inside] = vals[own_r[inside], own_c[inside]]
        good = inside & np.isfinite(own_val)

        # Bilinear over the finite corners of the surrounding 2x2 block.
        if good.any():
            ug, vg = u[good], v[good]
            c0 = np.floor(ug).astype(np.int64)
            r0 = np.floor(vg).astype(np.int64)
            fu, fv = ug - c0, vg - r0
            acc = np.zeros(len(ug))
            wsum = np.zeros(len(ug))
            for dr, dc, wt in (
                (0, 0, (1 - fv) * (1 - fu)),
                (0, 1, (1 - fv) * fu),
                (1, 0, fv * (1 - fu)),
                (1, 1, fv * fu),
            ):
                rr, cc = r0 + dr, c0 + dc
                ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
                val = np.full(len(ug), np.inf)
                val[ok] = vals[rr[ok], cc[ok]]
                fin = np.isfinite(val)
                acc[fin] += wt[fin] * val[fin]
                wsum[fin] += wt[fin]
            # The own cell is finite, so wsum > 0 unless the point sits exactly on a corner
            # whose weight is 0 for the own cell; fall back to the own cell value then.
            res = np.where(wsum > 0, acc / np.where(wsum > 0, wsum, 1.0), own_val[good])
            out[good] = self._euclidean_bounds(p[good], res, cell)

        # Snap: blocked (or unreachable) own cell, look at the neighbourhood.
        snap = inside & ~good
        if snap.any():
            idx = np.nonzero(snap)[0]
            best = np.full(len(idx), np.inf)
            k = SNAP_NEIGHBOURHOOD_CELLS
            for dr in range(-k, k + 1):
                for dc in range(-k, k + 1):
                    if dr == 0 and dc == 0:
                        continue
                    rr, cc = own_r[idx] + dr, own_c[idx] + dc
                    ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
                    val = np.full(len(idx), np.inf)
                    val[ok] = vals[rr[ok], cc[ok]]
                    cx = grid.origin[0] + (cc + 0.5) * cell
                    cy = grid.origin[1] + (rr + 0.5) * cell
                    cand = val + np.hypot(p[idx, 0] - cx, p[idx, 1] - cy)
                    np.minimum(best, cand, out=best)
            fin = np.isfinite(best)
            best[fin] = self._euclidean_bounds(p[idx[fin]], best[fin], cell)
            out[idx] = best
        return out

    def _euclidean_bounds(self, p: np.ndarray, d: np.ndarray, cell: float) -> np.ndarray:
        """Apply what the straight line to the nearest goal proves about the geodesic.

        The geodesic is never shorter than the straight line, so the interpolated value is
        raised to it (bilinear reads of a min-of-cones field dip below it on the ridges
        between goals). Within NEAR_GOAL_CELLS of a goal the straight line is taken as the
        answer: bilinear interpolation cannot reproduce the cone tip.
        """
        if self._goal_tree is None:
            return d
        d_goal, _ = self._goal_tree.query(p)
        return np.where(d_goal <= NEAR_GOAL_CELLS * cell, d_goal, np.maximum(d, d_goal))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return self.lookup(points)

    @property
    def reachable(self) -> np.ndarray:
        """(H, W) bool: free cells with a finite distance."""
        return np.isfinite(self.values)
