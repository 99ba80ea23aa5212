"""The per-query grid A* baselines of the benchmarks: correct costs, no corner cutting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.sim.navgrid import NavigableGrid
from geodesic_reference import NearestGoalAStar, astar_8connected

CELL = 0.05


def centre(grid: NavigableGrid, r: int, c: int) -> np.ndarray:
    return grid.cell_to_world(np.array([[r, c]]))[0]


def test_diagonal_steps_cost_sqrt2_and_straight_steps_one():
    grid = NavigableGrid(free=np.ones((20, 20), dtype=bool), origin=(0.0, 0.0), cell_size=CELL)
    s = centre(grid, 2, 2)
    assert astar_8connected(grid, s, centre(grid, 2, 12)) == pytest.approx(10 * CELL)
    assert astar_8connected(grid, s, centre(grid, 7, 7)) == pytest.approx(5 * math.sqrt(2) * CELL)
    # Octile: 4 diagonal + 6 straight.
    assert astar_8connected(grid, s, centre(grid, 6, 12)) == pytest.approx((4 * math.sqrt(2) + 6) * CELL)


def test_no_corner_cutting_and_unreachable():
    free = np.ones((3, 3), dtype=bool)
    free[0, 1] = free[1, 0] = False  # (0, 0) touches (1, 1) only at a corner
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=CELL)
    assert astar_8connected(grid, centre(grid, 0, 0), centre(grid, 1, 1)) == math.inf
    # (1, 1) -> (0, 2) would cut the blocked (0, 1): two straight steps instead of a diagonal.
    assert astar_8connected(grid, centre(grid, 1, 1), centre(grid, 0, 2)) == pytest.approx(2 * CELL)
    assert astar_8connected(grid, centre(grid, 1, 1), centre(grid, 2, 2)) == pytest.approx(math.sqrt(2) * CELL)


def test_nearest_goal_search_equals_the_minimum_of_single_goal_searches():
    free = np.ones((40, 60), dtype=bool)
    free[:30, 28:32] = False  # a wall with a gap at the top
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=CELL)
    rng = np.random.default_rng(0)
    fp = grid.free_points()
    goals = fp[rng.integers(len(fp), size=6)]
    search = NearestGoalAStar(grid, goals)
    for s in fp[rng.integers(len(fp), size=15)]:
        single = min(astar_8connected(grid, s, g) for g in goals)
        assert search.distance(s) == pytest.approx(single, abs=1e-9)
