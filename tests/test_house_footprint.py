"""Obstacles from the real shapes (issue 19, item 4): a catalog piece blocks the vertical
projection of its geometry between the step height and the agent's height, not its box.

The rule's own checks use the primitives' triangles (no catalog needed); the catalog
checks skip, saying so, where the Sweet Home 3D catalogs are not installed.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from compassnav.sim.assets import catalogs_installed
from compassnav.sim.assets.source import furniture_library
from compassnav.sim.config import HouseConfig
from compassnav.sim.procedural.footprint import (
    STEP_HEIGHT,
    band_polygons,
    occupied_cells,
    place_triangles,
)
from compassnav.sim.procedural.furniture import Placed
from compassnav.sim.procedural.house import (
    _paint,
    _triangles,
    build_grids,
    generate_house,
    grid_frame,
    piece_cells,
)
from compassnav.sim.procedural.layout import generate_layout
from compassnav.sim.procedural.primitives import box, cylinder

CELL = 0.05
ORIGIN = (0.0, 0.0)
SHAPE = (60, 60)
AGENT = 1.5  # the band's top: the default camera height
RADIUS = 0.17
needs_catalog = pytest.mark.skipif(not catalogs_installed(), reason="no Sweet Home 3D catalogs installed "
                                   "(Debian: apt install sweethome3d-furniture)")  # fmt: skip
CATALOG = HouseConfig(furniture="catalog")


def _cells(tris: np.ndarray, z0: float = STEP_HEIGHT, z1: float = AGENT) -> np.ndarray:
    grid = np.zeros(SHAPE, dtype=bool)
    r0, c0, mask = occupied_cells(band_polygons(tris, z0, z1), ORIGIN, CELL, SHAPE)
    grid[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]] = mask
    return grid


def _box_cells(b: tuple[float, float, float, float]) -> np.ndarray:
    grid = np.zeros(SHAPE, dtype=bool)
    _paint(grid, b, ORIGIN, CELL, True)
    return grid


# ---------------------------------------------------------------- the rule (no catalog needed)
def test_a_solid_block_occupies_its_box_cells() -> None:
    for centre, size in (((1.013, 1.27, 0.4), (0.61, 0.43, 0.8)), ((1.5, 1.5, 1.0), (0.8, 1.2, 2.0))):
        x, y, _ = centre
        b = (x - size[0] / 2, y - size[1] / 2, x + size[0] / 2, y + size[1] / 2)
        assert np.array_equal(_cells(box(centre, size)), _box_cells(b)), centre  # (the tall one: only its sides in the band)


def test_a_thin_leg_blocks_and_what_lies_outside_the_band_does_not() -> None:
    leg = cylinder(1.012, 1.337, 0.0, 0.01, 0.45)  # 2 cm across: no cell centre falls in it
    got = _cells(leg)
    assert 1 <= got.sum() <= 4 and got[int(1.337 / CELL), int(1.012 / CELL)]
    seat = box((1.2, 1.2, 0.45), (0.4, 0.4, 0.04))
    splayed = cylinder(1.562, 1.2, 0.0, 0.01, 0.45)  # 16 cm out from the seat's edge
    assert not (_cells(splayed) & ~_cells(np.concatenate([seat, splayed]))).any()
    assert not _cells(box((1.0, 1.0, 0.1), (0.5, 0.5, 0.2))).any()  # a rug-high slab: stepped over
    assert not _cells(box((1.0, 1.0, 1.8), (0.5, 0.5, 0.5))).any()  # above the agent's head
    assert _cells(box((1.0, 1.0, 1.8), (0.5, 0.5, 0.5)), z1=2.2).sum() == 100  # ... which a taller agent meets


def test_a_table_blocks_its_top_and_an_l_blocks_its_own_shape() -> None:
    top = box((1.5, 1.5, 0.73), (1.0, 0.6, 0.04))
    legs = np.concatenate([cylinder(1.5 + sx * 0.45, 1.5 + sy * 0.25, 0.0, 0.02, 0.71) for sx in (-1, 1) for sy in (-1, 1)])
    table = _cells(np.concatenate([top, legs]))
    assert np.array_equal(table, _box_cells((1.0, 1.2, 2.0, 1.8)))
    ell = np.concatenate([box((1.0, 1.0, 0.4), (1.0, 0.4, 0.8)), box((0.7, 1.5, 0.4), (0.4, 0.6, 0.8))])
    got = _cells(ell)
    hull = _box_cells((0.5, 0.8, 1.5, 1.8))
    assert got.sum() < hull.sum() and not (got & ~hull).any()
    assert not got[int(1.6 / CELL), int(1.3 / CELL)]  # the L's empty corner stays free


# ---------------------------------------------------------------- catalog pieces
@pytest.fixture(scope="module")
def library():  # noqa: ANN201
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed (Debian: apt install sweethome3d-furniture)")
    return furniture_library("catalog", None)  # the footprint rule on the artists' meshes


def _piece(model: str, size: tuple[float, float, float], elevation: float = 0.0, name: str = "chair") -> Placed:
    return Placed(name, 0, 1.512, 1.487, 1, size, model, 1.0, elevation)


def _grid(patch: tuple[int, int, np.ndarray]) -> np.ndarray:
    grid = np.zeros(SHAPE, dtype=bool)
    r0, c0, mask = patch
    grid[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]] = mask
    return grid


@needs_catalog
def test_a_catalog_chair_blocks_its_seat_legs_and_back_not_its_box(library) -> None:  # noqa: ANN001
    checked = 0
    for entry in library.goals("chair"):
        model = library.model(entry.id)
        p = _piece(entry.id, model.size_m)
        blocked = _grid(piece_cells(p, library, ORIGIN, SHAPE, CELL, AGENT, AGENT).blocks)
        boxed = _box_cells(p.box)
        tris = place_triangles(_triangles(library, entry.id), p.x, p.y, p.yaw, 0.0, 1.0)
        legs = _cells(tris, STEP_HEIGHT, STEP_HEIGHT + 0.1)  # below any seat: the legs alone
        if not legs.any() or legs.sum() > 0.4 * boxed.sum():
            continue  # a chair on a solid base or a single pedestal: no legs to find
        assert blocked.sum() < boxed.sum(), entry.id
        # every leg's cell, or (a leg splayed out by less than a cell) one it borders, as a box's edge
        near = ndimage.binary_dilation(blocked, structure=np.ones((3, 3), dtype=bool))
        assert not (legs & ~near).any(), entry.id
        assert not (blocked & ~ndimage.binary_dilation(boxed, structure=np.ones((3, 3), dtype=bool))).any(), entry.id
        checked += 1
    assert checked >= 1  # the catalog has chairs on legs


@needs_catalog
def test_a_piece_hung_above_the_agent_blocks_nothing(library) -> None:  # noqa: ANN001
    hung = [e.id for e in library.distractors("cabinet") if library.model(e.id).elevation > 1.0]
    assert hung, "the catalog has wall cabinets"
    for model_id in hung:
        model = library.model(model_id)
        p = _piece(model_id, model.size_m, model.elevation, "cabinet")
        assert _grid(piece_cells(p, library, ORIGIN, SHAPE, CELL, 0.88, 0.88).blocks).sum() == 0  # habitat's 0.88 m agent
        assert _grid(piece_cells(p, library, ORIGIN, SHAPE, CELL, model.elevation + 0.3, 1.5).blocks).sum() > 0
    tv = next(e.id for e in library.goals("tv_monitor"))
    size = library.model(tv).size_m
    assert _grid(piece_cells(_piece(tv, size, AGENT + 0.01, "tv_monitor"), library, ORIGIN, SHAPE, CELL, AGENT, AGENT).blocks).sum() == 0


def _inside_or_near(points: np.ndarray, polys: np.ndarray, reach: float) -> np.ndarray:
    """(N,) bool: each point lies in one of the convex polygons (P, M, 2) or within
    ``reach`` of its edges."""
    out = np.zeros(len(points), dtype=bool)
    a = polys
    b = np.roll(polys, -1, axis=1)
    e = b - a
    area = np.sum(a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1], axis=1)
    for n, q in enumerate(points):
        d = q - a
        t = np.clip(np.sum(d * e, axis=2) / np.maximum(np.sum(e * e, axis=2), 1e-18), 0.0, 1.0)
        near = np.hypot(*(d - t[..., None] * e).transpose(2, 0, 1)).min() < reach
        cross = e[..., 0] * d[..., 1] - e[..., 1] * d[..., 0]
        inside = (area != 0) & (np.all(np.sign(area)[:, None] * cross >= 0, axis=1))
        out[n] = near or inside.any()
    return out


@needs_catalog
def test_the_agent_never_stands_in_catalog_geometry(library) -> None:  # noqa: ANN001
    """Every free cell centre lies outside the band's geometry, at least the agent radius
    less a cell (the rasterisation's error, as for boxes) from it."""
    checked = 0
    for seed in (1, 2):
        h = generate_house(seed, CATALOG, build_mesh=False)
        for p in h.placed:
            if p.model is None or len(_triangles(library, p.model)) > 20000:
                continue  # (the densest models: the same rule, only slower to check here)
            tris = place_triangles(_triangles(library, p.model), p.x, p.y, p.yaw, p.elevation, p.scale)
            polys = band_polygons(tris, STEP_HEIGHT, AGENT)
            x0, y0, x1, y1 = p.box
            free = h.navgrid.free_points()
            near = free[(free[:, 0] > x0 - 0.3) & (free[:, 0] < x1 + 0.3) & (free[:, 1] > y0 - 0.3) & (free[:, 1] < y1 + 0.3)]
            for group in polys:
                assert not _inside_or_near(near, group, RADIUS - CELL).any(), p.model
            checked += 1
    assert checked >= 10


@needs_catalog
def test_catalog_houses_free_space_under_and_around_the_shapes() -> None:
    """The shapes free space the boxes held (legs, overhangs, round pots), never the other
    way, beyond a few cells where a model's mesh pokes out of its rounded box."""
    for seed in (1, 2, 3):
        h = generate_house(seed, CATALOG, build_mesh=False)
        layout = generate_layout(np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[0]), CATALOG)
        boxes, box_obstacles, _ = build_grids(layout, h.placed, CELL, RADIUS)
        assert h.obstacles.sum() < box_obstacles.sum()
        assert (h.obstacles & ~box_obstacles).sum() <= 10
        assert h.navgrid.free.sum() > boxes.free.sum()
        assert grid_frame(layout, CELL)[1] == h.obstacles.shape


def test_primitive_houses_block_their_geometry_not_their_boxes() -> None:
    """A primitive blocks the projection of its geometry (a round pot its disc, a TV on a
    stand its screen and foot), never more than its box beyond a handle's cell or two."""
    h = generate_house(3, build_mesh=False)
    layout = generate_layout(np.random.default_rng(np.random.SeedSequence(3).spawn(3)[0]), HouseConfig())
    boxes, box_obstacles, _ = build_grids(layout, h.placed, CELL, RADIUS)
    assert h.obstacles.sum() < box_obstacles.sum()
    assert (h.obstacles & ~box_obstacles).sum() <= 40  # handles and knobs past their boxes: a cell or two each
    assert h.navgrid.free.sum() > boxes.free.sum()
