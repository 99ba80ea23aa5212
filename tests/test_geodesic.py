"""Geodesic distance fields against the exact visibility-graph reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from compassnav.sim.geodesic import (
    DistanceField,
    DistanceFieldCache,
    GeometryCache,
    clear_geometry_cache,
    geodesic_distance,
    geometry_cache,
    grid_fingerprint,
    grid_geometry,
    march,
)
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.house import GOAL_CATEGORIES, generate_house
from geodesic_reference import (
    VisibilityGraph,
    exact_geodesic,
    free_region_from_grid,
    free_region_from_obstacles,
)

CELL = 0.05
RADIUS = 0.18
MEAN_REL_ERROR_TARGET = 0.015  # issue 2; fmm order 2 at 5 cm: benchmarks/README.md, "Geodesic distance"
EXACT_TOLERANCE_M = 1e-6
"""Lookups are exact on the free-cell geometry: what is left is floating point (~1e-15 m)."""
FMM_BIAS_FLOOR = 1e-3
"""The fmm field alone runs long by ~+0.2-0.5% on these houses; the bias test first checks it can
see that bias (signed mean above this), then that exact lookups do not have it."""


def grid_from_region(region, size: float, cell: float = CELL) -> NavigableGrid:
    """Free cells = cell centres inside the free region (what a rasteriser does)."""
    n = int(round(size / cell))
    xs = (np.arange(n) + 0.5) * cell
    xx, yy = np.meshgrid(xs, xs)
    return NavigableGrid(
        free=shapely.contains_xy(region, xx, yy), origin=(0.0, 0.0), cell_size=cell
    )


@pytest.fixture(scope="module")
def world():
    """A 10 m house-like floor: random furniture boxes plus a wall with a door gap."""
    rng = np.random.default_rng(3)
    size = 10.0
    obstacles = [box(4.9, 0.0, 5.05, 4.0), box(4.9, 5.0, 5.05, 10.0)]  # wall, 1 m door at y 4..5
    for _ in range(10):
        x, y = rng.uniform(0.5, 9.0, 2)
        w, h = rng.uniform(0.3, 1.5, 2)
        obstacles.append(box(x, y, x + w, y + h))
    region = free_region_from_obstacles((0.0, 0.0, size, size), obstacles, RADIUS)
    grid = grid_from_region(region, size)
    return region, grid, VisibilityGraph(region)


def sample_inside(rng, region, grid, n):
    pts = grid.free_points()
    pts = pts[rng.integers(len(pts), size=4 * n)] + rng.uniform(-CELL / 2, CELL / 2, (4 * n, 2))
    keep = shapely.contains_xy(region, pts[:, 0], pts[:, 1]) & grid.is_navigable(pts)
    return pts[keep][:n]


def test_accuracy_against_exact_reference(world):
    region, grid, graph = world
    rng = np.random.default_rng(0)
    starts = sample_inside(rng, region, grid, 60)
    goals = sample_inside(rng, region, grid, 60)
    errors = []
    for s, g in zip(starts, goals, strict=True):
        exact = graph.distance(s, g[None])
        if not math.isfinite(exact) or exact < 1.0:
            continue
        approx = DistanceField(grid, g[None]).lookup(s[None])[0]
        errors.append(abs(approx - exact) / exact)
    errors = np.asarray(errors)
    assert len(errors) >= 40
    assert errors.mean() <= MEAN_REL_ERROR_TARGET, errors.mean()
    assert errors.max() <= 4 * MEAN_REL_ERROR_TARGET, errors.max()


def test_multi_source_is_min_over_sources(world):
    region, grid, _ = world
    rng = np.random.default_rng(1)
    goals = sample_inside(rng, region, grid, 5)
    queries = sample_inside(rng, region, grid, 300)
    together = DistanceField(grid, goals).lookup(queries)
    separate = np.min([DistanceField(grid, g[None]).lookup(queries) for g in goals], axis=0)
    np.testing.assert_allclose(together, separate, rtol=0.01, atol=2 * CELL)


def test_goal_point_has_zero_distance_and_free_space_is_euclidean():
    grid = NavigableGrid(free=np.ones((100, 100), dtype=bool), origin=(-2.5, -2.5), cell_size=CELL)
    goal = np.array([[0.013, -0.021]])
    field = DistanceField(grid, goal)
    assert field.lookup(goal)[0] == pytest.approx(0.0, abs=0.01)
    q = np.random.default_rng(0).uniform(-2.4, 2.4, (500, 2))
    euclid = np.hypot(*(q - goal).T)
    far = euclid > 0.5
    rel = np.abs(field.lookup(q)[far] - euclid[far]) / euclid[far]
    assert rel.mean() < 0.005


def test_unreachable_is_inf():
    free = np.ones((60, 120), dtype=bool)
    free[:, 58:62] = False  # a full-height wall splits the grid in two
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=CELL)
    field = DistanceField(grid, np.array([[0.5, 1.5]]))
    left, right = np.array([[2.0, 1.0]]), np.array([[4.0, 1.0]])
    assert math.isfinite(field.lookup(left)[0])
    assert field.lookup(right)[0] == math.inf
    assert field.lookup(np.array([[100.0, 100.0]]))[0] == math.inf  # off the grid
    assert field.lookup(np.array([[3.0, 1.0]]))[0] == math.inf  # deep inside the wall
    # No goal in free space: everything unreachable.
    assert np.all(DistanceField(grid, np.zeros((0, 2))).values == math.inf)
    assert np.all(DistanceField(grid, np.array([[3.0, 1.5]])).values == math.inf)
    assert exact_geodesic(free_region_from_grid(grid), left[0], right) == math.inf


def test_point_just_inside_an_obstacle_snaps_to_a_free_neighbour():
    free = np.ones((40, 40), dtype=bool)
    free[:, 20:] = False
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=CELL)
    field = DistanceField(grid, np.array([[0.1, 1.0]]))
    edge = field.lookup(np.array([[0.99, 1.0]]))[0]
    inside = field.lookup(np.array([[1.01, 1.0]]))[0]  # 1 cm into the blocked cell
    assert math.isfinite(inside) and inside == pytest.approx(edge + 0.02, abs=0.03)


def test_lookups_are_vectorised_and_shape_preserving(world):
    region, grid, _ = world
    field = DistanceField(grid, grid.free_points()[:1])
    q = np.random.default_rng(2).uniform(0, 10, (10_000, 2))
    out = field.lookup(q)
    assert out.shape == (10_000,)
    one_by_one = np.array([field.lookup(p)[0] for p in q[:50]])
    np.testing.assert_array_equal(out[:50], one_by_one)
    assert field.lookup(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(ValueError, match="expected"):
        field.lookup(np.zeros((3, 3)))


def test_interpolation_is_continuous_across_cells():
    grid = NavigableGrid(free=np.ones((50, 50), dtype=bool), origin=(0.0, 0.0), cell_size=CELL)
    field = DistanceField(grid, np.array([[0.2, 0.2]]))
    xs = np.linspace(1.0, 2.0, 2001)
    d = field.lookup(np.stack([xs, np.full_like(xs, 1.3)], axis=1))
    assert np.max(np.abs(np.diff(d))) < 2 * (xs[1] - xs[0])


def test_cache_reuses_fields_and_is_bounded(world):
    _, grid, _ = world
    cache = DistanceFieldCache(maxsize=2)
    pts = grid.free_points()
    a, b, c = pts[:3], pts[100:102], pts[200:201]
    fa = cache.get(grid, a)
    assert cache.get(grid, a[::-1]) is fa  # same goal set in another order
    assert (cache.hits, cache.misses) == (1, 1)
    cache.get(grid, b)
    cache.get(grid, c)  # evicts a (least recently used)
    assert len(cache) == 2
    assert cache.get(grid, a) is not fa
    copy = NavigableGrid(free=grid.free.copy(), origin=grid.origin, cell_size=grid.cell_size)
    assert grid_fingerprint(copy) == grid_fingerprint(grid)
    assert cache.get(copy, a) is cache.get(grid, a)
    q = pts[::997]
    np.testing.assert_array_equal(
        geodesic_distance(grid, q, c, cache=cache), DistanceField(grid, c).lookup(q)
    )
    with pytest.raises(ValueError):
        DistanceFieldCache(maxsize=0)


def test_geometry_cache_is_public_keyed_by_content_and_clearable(world):
    """The corner graph every field of a grid shares is reached through the public cache API
    (benchmarks clear it to time a scene's first field cold), never a module global."""
    _, grid, _ = world
    pts = grid.free_points()
    clear_geometry_cache()
    shared = geometry_cache()
    assert len(shared) == 0
    geo = grid_geometry(grid)
    copy = NavigableGrid(free=grid.free.copy(), origin=grid.origin, cell_size=grid.cell_size)
    assert grid_geometry(copy) is geo  # same content, same geometry
    assert DistanceField(grid, pts[:2]).geometry is geo
    assert len(shared) == 1 and shared.hits >= 2
    clear_geometry_cache()
    rebuilt = grid_geometry(grid)
    assert rebuilt is not geo
    np.testing.assert_array_equal(rebuilt.corner_vis, geo.corner_vis)
    np.testing.assert_array_equal(rebuilt.corner_cells, geo.corner_cells)
    small = GeometryCache(maxsize=1)
    other = NavigableGrid(free=np.ones((6, 6), dtype=bool), origin=(0.0, 0.0), cell_size=CELL)
    first = small.get(grid)
    small.get(other)  # evicts the first grid's geometry
    assert len(small) == 1 and small.get(grid) is not first
    assert (small.hits, small.misses) == (0, 3)
    with pytest.raises(ValueError):
        GeometryCache(maxsize=0)


def test_march_is_the_fields_guide(world):
    _, grid, _ = world
    goals = grid.free_points()[:3]
    np.testing.assert_array_equal(march(grid, goals), DistanceField(grid, goals).values)


def test_reference_on_known_geometry():
    # Around one square obstacle: start and goal on opposite sides, path hugs two corners.
    region = box(0, 0, 6, 6).difference(box(2, 2, 4, 4))
    s, g = np.array([1.0, 3.0]), np.array([5.0, 3.0])
    expected = 2 * math.hypot(1.0, 1.0) + 2.0
    assert exact_geodesic(region, s, g[None]) == pytest.approx(expected, abs=1e-9)
    assert exact_geodesic(region, s, np.array([[1.0, 5.0]])) == pytest.approx(2.0)
    assert exact_geodesic(region, s, np.array([[3.0, 3.0]])) == math.inf  # goal in the obstacle


def test_real_house_accuracy_and_connectivity():
    """On a generated house: the field reaches the whole (connected) floor and stays within
    the error target against the exact geodesic through the grid's free cell centres."""
    house = generate_house(1, build_mesh=False)
    grid = house.navgrid
    graph = VisibilityGraph(free_region_from_grid(grid))
    rng = np.random.default_rng(4)
    fp = grid.free_points()
    goals = np.concatenate([o.view_points for o in house.objects if len(o.view_points)])
    assert np.isfinite(DistanceField(grid, goals).values[grid.free]).all()
    errors = []
    for s, g in fp[rng.integers(len(fp), size=(25, 2))]:
        exact = graph.distance(s, g[None])
        if math.isfinite(exact) and exact >= 1.0:
            errors.append(abs(DistanceField(grid, g[None]).lookup(s[None])[0] - exact) / exact)
    assert len(errors) >= 15
    assert np.mean(errors) <= MEAN_REL_ERROR_TARGET


@pytest.mark.parametrize("seed", [1, 2])
def test_no_long_bias_on_real_houses(seed):
    """Real goal sets (every view point of a category) on generated houses: lookups at random
    continuous points agree with the exact shortest path through the free cells, so the signed
    error (the bias the fmm field alone has) is zero, near goals too."""
    house = generate_house(seed, build_mesh=False)
    grid = house.navgrid
    category = sorted({o.category for o in house.objects} & set(GOAL_CATEGORIES))[0]
    goals = house.goal_view_points(category)
    graph = VisibilityGraph(free_region_from_grid(grid))
    rng = np.random.default_rng(seed)
    fp = grid.free_points()
    # Half anywhere, half within 0.5 m of a view point (where bilinear reads overshot most).
    near = goals[rng.integers(len(goals), size=40)] + rng.uniform(-0.5, 0.5, (40, 2))
    anywhere = fp[rng.integers(len(fp), size=40)] + rng.uniform(-CELL / 2, CELL / 2, (40, 2))
    q = np.concatenate([anywhere, near])
    q = q[graph.contains(q)]
    ref = np.array([graph.distance(p, goals) for p in q])
    ok = np.isfinite(ref) & (ref > 0)
    assert ok.sum() >= 60
    field = DistanceField(grid, goals)
    exact = field.lookup(q[ok])
    fmm = field.fmm_lookup(q[ok])
    assert np.mean((fmm - ref[ok]) / ref[ok]) > FMM_BIAS_FLOOR  # the bias is there to see
    np.testing.assert_allclose(exact, ref[ok], rtol=0, atol=EXACT_TOLERANCE_M)
    assert abs(np.mean((exact - ref[ok]) / ref[ok])) < EXACT_TOLERANCE_M


def test_one_cell_corridor_and_pinch_point_are_passable():
    """fmm marches through one-cell-wide corridors and pinch points (two free blocks that share
    one cell centre); lookups and the reference both take those shortcuts, exactly."""
    free = np.zeros((20, 30), dtype=bool)
    free[2:18, 2:10] = True
    free[2:18, 20:28] = True
    free[5, 10:20] = True  # a one-cell corridor joins the rooms at row 5
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=1.0)
    s, g = np.array([3.5, 15.5]), np.array([25.5, 15.5])
    # To the corridor mouth (the room's last centre), along it, then to the goal.
    expected = math.dist(s, (9.5, 5.5)) + 11.0 + math.dist((20.5, 5.5), g)
    assert DistanceField(grid, g[None]).lookup(s[None])[0] == pytest.approx(expected, abs=1e-9)
    assert exact_geodesic(grid, s, g[None]) == pytest.approx(expected, abs=1e-9)

    free = np.zeros((10, 10), dtype=bool)
    free[1:5, 1:5] = True
    free[4:8, 4:8] = True  # the two blocks share cell (4, 4): their polygons touch at its centre
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=1.0)
    s, g = np.array([1.5, 3.5]), np.array([7.5, 5.5])
    expected = math.dist(s, (4.5, 4.5)) + math.dist((4.5, 4.5), g)
    assert DistanceField(grid, g[None]).lookup(s[None])[0] == pytest.approx(expected, abs=1e-9)
    assert exact_geodesic(grid, s, g[None]) == pytest.approx(expected, abs=1e-9)


def test_lookups_are_path_lengths_never_shorter_than_exact(world):
    """Every lookup is the length of a real path (first leg straight to a visible anchor), so
    even off the reference's domain it is never below the exact distance."""
    region, grid, _ = world
    cells = VisibilityGraph(free_region_from_grid(grid))
    rng = np.random.default_rng(5)
    goals = sample_inside(rng, region, grid, 3)
    q = sample_inside(rng, region, grid, 200)
    q = q[cells.contains(q)]
    ref = np.array([cells.distance(p, goals) for p in q])
    d = DistanceField(grid, goals).lookup(q)
    fin = np.isfinite(ref)
    assert fin.sum() >= 150
    assert np.all(d[fin] >= ref[fin] - EXACT_TOLERANCE_M)
    np.testing.assert_allclose(d[fin], ref[fin], rtol=0, atol=EXACT_TOLERANCE_M)
