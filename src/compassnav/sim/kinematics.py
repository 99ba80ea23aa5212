"""Agent kinematics on the navigable grid: habitat-sim's primitive actions, without physics.

The agent is a disc of ``AgentConfig.radius``; the :class:`NavigableGrid` is already eroded by
that radius, so the agent's centre may stand exactly on free cells and collision checking is a
point-in-free-cell test along the motion. MOVE_FORWARD is traced cell by cell with an exact
grid traversal (Amanatides & Woo), so a segment that clips the corner of a blocked cell is
caught however short the clip; sampling at half-cell steps could skip it.

Blocked moves follow habitat-sim (``habitat_sim/simulator.py``, ``_try_step``):

* sliding off (habitat ObjectNav's setting, our default): the agent stops at the wall, the
  last free point of the segment;
* sliding on (habitat-sim's global default): the blocked remainder of the move is projected
  onto the wall (the component across the blocking cell edge is dropped) and traced again, so
  the agent slides along walls.

A step is a collision when the distance actually moved is shorter than asked by more than
habitat-sim's ``EPS`` (1e-5 m). Turns never collide. Everything is pure and deterministic.
"""

from __future__ import annotations

import math

import numpy as np

from compassnav.sim.config import AgentConfig
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Pose, PrimitiveAction, wrap_angle

COLLISION_EPS_M = 1e-5
"""habitat-sim: ``collided = (dist_moved_after_filter + EPS) < dist_moved_before_filter``."""

WALL_BACKOFF_M = 1e-6
"""A blocked move stops this far before the blocking cell edge, so the end point lies inside
the last free cell despite floating-point rounding (far below any cell size)."""

MAX_SLIDES = 2
"""Wall projections per sliding step: one wall, then the second wall of a corner."""

_MIN_REMAINDER_M = 1e-9  # remainders shorter than this are not traced again


class Kinematics:
    """Applies primitive actions to poses on one navigable grid."""

    def __init__(self, navgrid: NavigableGrid, config: AgentConfig | None = None) -> None:
        self.grid = navgrid
        self.config = config or AgentConfig()
        self.turn = math.radians(self.config.turn_deg)

    def step(self, pose: Pose, action: PrimitiveAction) -> tuple[Pose, bool, float]:
        """(new pose, collided, metres moved) after ``action`` from ``pose``.

        Raises ValueError if ``pose`` is not on a free cell (the simulator never puts the
        agent there) or the action is unknown.
        """
        action = PrimitiveAction(action)
        if action == PrimitiveAction.STOP:
            return pose, False, 0.0
        if action == PrimitiveAction.TURN_LEFT:
            return Pose(pose.x, pose.y, wrap_angle(pose.yaw + self.turn)), False, 0.0
        if action == PrimitiveAction.TURN_RIGHT:
            return Pose(pose.x, pose.y, wrap_angle(pose.yaw - self.turn)), False, 0.0
        return self.move(pose, self.config.forward_step)

    def move(self, pose: Pose, distance: float) -> tuple[Pose, bool, float]:
        """Move ``distance`` metres along the heading, stopping or sliding at walls."""
        start = np.array([pose.x, pose.y], dtype=np.float64)
        if not self._free(start):
            raise ValueError(f"pose ({pose.x:.3f}, {pose.y:.3f}) is not on the navigable grid")
        vec = distance * np.array([math.cos(pose.yaw), math.sin(pose.yaw)])
        pos = start
        slides = MAX_SLIDES if self.config.allow_sliding else 0
        while True:
            t, axis = self._trace(pos, vec)
            pos = self._advance(pos, vec, t, blocked=axis is not None)
            if axis is None or slides == 0:
                break
            rest = (1.0 - t) * vec
            rest[axis] = 0.0  # drop the component across the blocking edge: slide along it
            if math.hypot(rest[0], rest[1]) < _MIN_REMAINDER_M:
                break
            vec, slides = rest, slides - 1
        moved = float(math.hypot(pos[0] - start[0], pos[1] - start[1]))
        collided = moved + COLLISION_EPS_M < distance
        return Pose(float(pos[0]), float(pos[1]), pose.yaw), collided, moved

    # -- internals -------------------------------------------------------------------------
    def _free(self, p: np.ndarray) -> bool:
        """``grid.is_navigable`` of one point, in scalar arithmetic (the same IEEE operations:
        called a dozen times per forward step, numpy's per-call overhead dominated moves)."""
        grid = self.grid
        x, y = float(p[0]), float(p[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        col = math.floor((x - grid.origin[0]) / grid.cell_size)
        row = math.floor((y - grid.origin[1]) / grid.cell_size)
        h, w = grid.free.shape
        return 0 <= row < h and 0 <= col < w and bool(grid.free[row, col])

    def _advance(self, pos: np.ndarray, vec: np.ndarray, t: float, blocked: bool) -> np.ndarray:
        """``pos + t * vec``, backed off from the wall when blocked and kept on a free cell."""
        length = math.hypot(vec[0], vec[1])
        if blocked and length > 0:
            t = max(0.0, t - WALL_BACKOFF_M / length)
        end = pos + t * vec
        if self._free(end):
            return end
        # Rounding put the end point across the edge: bisect back towards the free start.
        lo, hi = 0.0, t
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self._free(pos + mid * vec):
                lo = mid
            else:
                hi = mid
        return pos + lo * vec

    def _trace(self, p0: np.ndarray, vec: np.ndarray) -> tuple[float, int | None]:
        """Walk the cells the segment ``p0 -> p0 + vec`` crosses.

        Returns (t, axis): the segment parameter in [0, 1] where it first enters a blocked
        (or off-grid) cell and the axis (0 = x, 1 = y) of the cell edge it crossed there, or
        (1.0, None) if the whole segment is free.
        """
        grid = self.grid
        cell = grid.cell_size
        h, w = grid.shape
        u = (p0[0] - grid.origin[0]) / cell  # continuous col
        v = (p0[1] - grid.origin[1]) / cell  # continuous row
        col, row = int(math.floor(u)), int(math.floor(v))
        du, dv = vec[0] / cell, vec[1] / cell
        step_c = 1 if du > 0 else -1
        step_r = 1 if dv > 0 else -1
        if du != 0:
            next_u = col + 1 if du > 0 else col
            t_max_c, t_delta_c = (next_u - u) / du, abs(1.0 / du)
        else:
            t_max_c, t_delta_c = math.inf, math.inf
        if dv != 0:
            next_v = row + 1 if dv > 0 else row
            t_max_r, t_delta_r = (next_v - v) / dv, abs(1.0 / dv)
        else:
            t_max_r, t_delta_r = math.inf, math.inf
        free = grid.free
        while True:
            # On an exact corner tie, step x first: the move must pass a free side cell.
            if t_max_c <= t_max_r:
                t, axis = t_max_c, 0
                if t > 1.0:
                    return 1.0, None
                col += step_c
                t_max_c += t_delta_c
            else:
                t, axis = t_max_r, 1
                if t > 1.0:
                    return 1.0, None
                row += step_r
                t_max_r += t_delta_r
            if not (0 <= row < h and 0 <= col < w) or not free[row, col]:
                return t, axis
