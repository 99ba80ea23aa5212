"""Agent kinematics: exact forward / turn values, collisions with sliding off and on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.sim.config import AgentConfig
from compassnav.sim.kinematics import COLLISION_EPS_M, Kinematics
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Pose, PrimitiveAction

CELL = 0.05
SIZE = 4.0  # metres, square room
WALL_X = 2.0  # a wall filling x >= WALL_X


def room_grid(wall: bool = True) -> NavigableGrid:
    """A 4 m square room: free inside a 1-cell border, blocked for x >= WALL_X when ``wall``."""
    n = int(round(SIZE / CELL))
    free = np.zeros((n, n), dtype=bool)
    free[1:-1, 1:-1] = True
    if wall:
        free[:, int(round(WALL_X / CELL)) :] = False
    return NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=CELL)


def kin(sliding: bool = False, wall: bool = True) -> Kinematics:
    return Kinematics(room_grid(wall), AgentConfig(allow_sliding=sliding))


def test_forward_moves_exactly_one_step():
    k = kin()
    for yaw in np.linspace(-math.pi, math.pi, 13):
        p = Pose(1.0, 2.0, float(yaw))
        q, collided, moved = k.step(p, PrimitiveAction.MOVE_FORWARD)
        assert not collided
        assert moved == pytest.approx(0.25, abs=1e-12)
        assert q.x == pytest.approx(1.0 + 0.25 * math.cos(yaw), abs=1e-12)
        assert q.y == pytest.approx(2.0 + 0.25 * math.sin(yaw), abs=1e-12)
        assert q.yaw == p.yaw


def test_turns_are_thirty_degrees_and_wrap():
    k = kin()
    p = Pose(1.0, 1.0, 0.0)
    q, collided, moved = k.step(p, PrimitiveAction.TURN_LEFT)
    assert (q.x, q.y, collided, moved) == (1.0, 1.0, False, 0.0)
    assert q.yaw == pytest.approx(math.radians(30))
    q, _, _ = k.step(p, PrimitiveAction.TURN_RIGHT)
    assert q.yaw == pytest.approx(-math.radians(30))
    # Six left turns from 0 reach pi (the closed end of (-pi, pi]), twelve come back to 0.
    for _ in range(6):
        p, _, _ = k.step(p, PrimitiveAction.TURN_LEFT)
    assert p.yaw == pytest.approx(math.pi)
    assert -math.pi < p.yaw <= math.pi
    for _ in range(6):
        p, _, _ = k.step(p, PrimitiveAction.TURN_LEFT)
    assert p.yaw == pytest.approx(0.0, abs=1e-12)


def test_stop_is_a_no_op():
    p = Pose(1.0, 1.0, 0.3)
    assert kin().step(p, PrimitiveAction.STOP) == (p, False, 0.0)


def test_blocked_step_stops_at_the_wall_without_sliding():
    k = kin(sliding=False)
    p = Pose(WALL_X - 0.1, 2.0, 0.0)  # facing the wall, 0.1 m away
    q, collided, moved = k.step(p, PrimitiveAction.MOVE_FORWARD)
    assert collided
    assert moved == pytest.approx(0.1, abs=1e-5)
    assert q.x < WALL_X and q.y == p.y
    # Against the wall: no further progress, still a collision.
    r, collided2, moved2 = k.step(q, PrimitiveAction.MOVE_FORWARD)
    assert collided2 and moved2 < COLLISION_EPS_M


def test_oblique_step_stops_without_sliding_and_slides_with_it():
    yaw = math.radians(45)
    p = Pose(WALL_X - 0.05, 2.0, yaw)
    q, collided, moved = kin(sliding=False).step(p, PrimitiveAction.MOVE_FORWARD)
    assert collided
    assert moved == pytest.approx(0.05 / math.cos(yaw), abs=1e-5)
    assert q.y == pytest.approx(2.0 + 0.05, abs=1e-5)  # stopped on the 45 deg line
    s, collided_s, moved_s = kin(sliding=True).step(p, PrimitiveAction.MOVE_FORWARD)
    assert collided_s  # sliding still counts: the move is shorter than asked
    # Slides along the wall: x pinned just before it, y carries the whole step's y component.
    assert s.x == pytest.approx(WALL_X, abs=1e-5) and s.x < WALL_X
    assert s.y == pytest.approx(2.0 + 0.25 * math.sin(yaw), abs=1e-5)
    assert moved_s > moved
    assert s.yaw == p.yaw


def test_sliding_into_a_corner_stops_there():
    k = kin(sliding=True)
    top = SIZE - CELL  # last free row's upper edge
    p = Pose(WALL_X - 0.05, top - 0.05, math.radians(45))
    q, collided, _ = k.step(p, PrimitiveAction.MOVE_FORWARD)
    assert collided
    assert q.x == pytest.approx(WALL_X, abs=1e-5) and q.y == pytest.approx(top, abs=1e-5)
    assert k.grid.is_navigable(np.array([[q.x, q.y]]))[0]


def test_clipping_a_blocked_cell_corner_is_caught():
    grid = room_grid(wall=False)
    grid.free[40, 41] = False  # one blocked cell at x in [2.05, 2.10], y in [2.00, 2.05]
    k = Kinematics(grid, AgentConfig())
    # A segment that crosses only the cell's corner (less than half a cell inside it).
    p = Pose(2.0, 1.84, math.atan2(0.2, 0.1))
    q, collided, moved = k.step(p, PrimitiveAction.MOVE_FORWARD)
    assert collided and moved < 0.25
    assert grid.is_navigable(np.array([[q.x, q.y]]))[0]


@pytest.mark.parametrize("sliding", [False, True])
def test_random_walks_never_leave_free_space(sliding):
    rng = np.random.default_rng(7)
    grid = room_grid(wall=False)
    # Scatter blocked blobs so walks hit walls from every angle.
    for r, c in rng.integers(5, 75, size=(12, 2)):
        grid.free[r - 3 : r + 3, c - 2 : c + 4] = False
    k = Kinematics(grid, AgentConfig(allow_sliding=sliding))
    start = grid.free_points()[rng.integers(len(grid.free_points()))]
    pose = Pose(float(start[0]), float(start[1]), 0.0)
    actions = rng.choice([1, 1, 1, 2, 3], size=800)
    collisions = 0
    for a in actions:
        new, collided, moved = k.step(pose, PrimitiveAction(int(a)))
        assert grid.is_navigable(np.array([[new.x, new.y]]))[0]
        assert moved <= 0.25 + 1e-12
        assert moved == pytest.approx(math.hypot(new.x - pose.x, new.y - pose.y), abs=1e-12)
        collisions += collided
        pose = new
    assert collisions > 0


def test_deterministic():
    k = kin(sliding=True)
    p = Pose(1.9, 1.0, 0.7)
    assert k.step(p, PrimitiveAction.MOVE_FORWARD) == k.step(p, PrimitiveAction.MOVE_FORWARD)


def test_pose_off_grid_is_rejected():
    with pytest.raises(ValueError, match="not on the navigable grid"):
        kin().step(Pose(3.0, 2.0, 0.0), PrimitiveAction.MOVE_FORWARD)


def test_scalar_free_test_matches_the_grid() -> None:
    """The kinematics' one-point free test is ``NavigableGrid.is_navigable``, including cell
    edges, points off the grid and non-finite ones."""
    k = kin()
    grid = k.grid
    rng = np.random.default_rng(0)
    h, w = grid.shape
    lo = np.array(grid.origin) - 2 * grid.cell_size
    hi = np.array(grid.origin) + np.array([w, h]) * grid.cell_size + 2 * grid.cell_size
    pts = rng.uniform(lo, hi, size=(4000, 2))
    edges = np.array(grid.origin) + rng.integers(-2, max(h, w) + 2, size=(1000, 2)) * grid.cell_size
    pts = np.vstack([pts, edges, [[math.nan, 1.0], [1.0, math.inf], [-math.inf, 0.0]]])
    want = grid.is_navigable(pts)
    got = np.array([k._free(p) for p in pts])
    assert want.any() and (~want).any()
    np.testing.assert_array_equal(got, want)
