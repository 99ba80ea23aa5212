"""Doors and windows from the catalog in the catalog houses' exterior walls (issue 19, item 2).

What must hold: every opening sits in an exterior wall, inside its room's stretch of it,
clear of the corners, of the others and of every piece that would hide it; the walls are
cut around exactly the openings' boxes; the models are drawn (squashed into the wall's
thickness, their surfaces at the wall's faces) and credited; and nothing that navigation
reads moves: the grids, objects and view points are those of the same house without them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.sim.assets import catalogs_installed
from compassnav.sim.assets.flatten import squashed
from compassnav.sim.assets.source import furniture_library
from compassnav.sim.config import HouseConfig
from compassnav.sim.mesh import Material
from compassnav.sim.procedural.house import House, generate_house
from compassnav.sim.procedural.layout import WallSegment
from compassnav.sim.procedural.openings import (
    FRONT_DOOR_CLEARANCE_M,
    FRONT_DOOR_ROOMS,
    OPENING_MARGIN_M,
    OPENING_SIDE_GAP_M,
    OPENING_TRIANGLES,
    WINDOW_FRONT_CLEARANCE_M,
    Opening,
    wall_boxes,
)
from compassnav.sim.procedural.render_gl import GLRenderer
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

CATALOG = HouseConfig(furniture="catalog")
SEEDS = (0, 1, 2)
TOL = 1e-6


@pytest.fixture(scope="module")
def houses() -> list[House]:
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed (Debian: apt install sweethome3d-furniture)")
    return [generate_house(s, CATALOG) for s in SEEDS]


def _assert_apart(openings: list[Opening]) -> None:
    """Openings on one wall keep at least the side gap between them."""
    for a in openings:
        for b in openings:
            if a is not b and a.wall == b.wall:
                assert b.lo - a.hi >= OPENING_SIDE_GAP_M - TOL or a.lo - b.hi >= OPENING_SIDE_GAP_M - TOL, (a, b)


def _room_side(w: WallSegment) -> tuple[int, int]:
    return (w.room_pos, 1) if w.room_pos >= 0 else (w.room_neg, -1)


def test_every_house_has_a_front_door_and_windows_in_exterior_walls(houses):
    library = furniture_library("catalog", CATALOG.model_triangles)
    for h in houses:
        doors = [o for o in h.openings if o.kind == "door"]
        windows = [o for o in h.openings if o.kind == "window"]
        assert len(doors) == 1 and len(windows) >= 3, (h.seed, len(doors), len(windows))
        for o in h.openings:
            w = h.walls[o.wall]
            assert (w.room_neg < 0) != (w.room_pos < 0), "openings go in exterior walls only"
            room, side = _room_side(w)
            kind = h.rooms[room].kind
            assert o.model in {e.id for e in library.openings(o.kind, kind)}
            r = h.rooms[room]
            lo, hi = (r.x0, r.x1) if w.axis == "x" else (r.y0, r.y1)
            assert lo + w.thickness / 2 + OPENING_MARGIN_M - TOL <= o.lo < o.hi <= hi - w.thickness / 2 - OPENING_MARGIN_M + TOL
            m = library.model(o.model)
            assert math.isclose(o.hi - o.lo, m.width) and math.isclose(o.z0, m.elevation)
            assert math.isclose(o.z1 - o.z0, m.height) and o.z1 < CATALOG.wall_height
            expected = {("x", 1): math.pi / 2, ("x", -1): -math.pi / 2, ("y", 1): 0.0, ("y", -1): math.pi}[(w.axis, side)]
            assert o.facing == expected, "the model's front faces into the room"
        assert h.rooms[_room_side(h.walls[doors[0].wall])[0]].kind in FRONT_DOOR_ROOMS
        _assert_apart(h.openings)
        assert {o.model for o in h.openings} <= set(h.models), "doors and windows are credited"
        assert library.attributions(list(h.models))


def test_no_piece_hides_an_opening(houses):
    for h in houses:
        for o in h.openings:
            w = h.walls[o.wall]
            room, side = _room_side(w)
            face = w.line + side * w.thickness / 2
            depth, above = (FRONT_DOOR_CLEARANCE_M, -1.0) if o.kind == "door" else (WINDOW_FRONT_CLEARANCE_M, o.z0)
            for p in h.placed:
                if p.room != room or p.top <= above:
                    continue
                x0, y0, x1, y1 = p.box
                near, far = (y0, y1) if w.axis == "x" else (x0, x1)
                lo, hi = (x0, x1) if w.axis == "x" else (y0, y1)
                gap = near - face if side > 0 else face - far
                apart = hi <= o.lo - OPENING_SIDE_GAP_M + TOL or lo >= o.hi + OPENING_SIDE_GAP_M - TOL
                assert gap >= depth or apart, (h.seed, o.model, p.spec_name)


def test_openings_change_the_picture_only(houses):
    plain = HouseConfig(furniture="catalog", openings=False)
    for h in houses:
        bare = generate_house(h.seed, plain)
        assert bare.openings == [] and h.openings
        assert np.array_equal(bare.navgrid.free, h.navgrid.free)
        assert np.array_equal(bare.obstacles, h.obstacles) and np.array_equal(bare.sight, h.sight)
        assert [(o.id, o.category, o.center.tolist()) for o in bare.objects] == [(o.id, o.category, o.center.tolist()) for o in h.objects]
        assert all(np.array_equal(a.view_points, b.view_points) for a, b in zip(bare.objects, h.objects, strict=True))
        # the same pieces in the same colours: every furniture vertex is unchanged
        assert np.array_equal(bare.mesh.positions[bare.mesh.instance > 0], h.mesh.positions[h.mesh.instance > 0])
        assert np.array_equal(bare.mesh.colors[bare.mesh.instance > 0], h.mesh.colors[h.mesh.instance > 0])
        textured_structure = (h.mesh.instance == 0) & (h.mesh.material == Material.TEXTURED)
        assert textured_structure.any() and not ((bare.mesh.instance == 0) & (bare.mesh.material == Material.TEXTURED)).any()


def _volume(w: WallSegment, z0: float, z1: float) -> float:
    x0, y0, x1, y1 = w.box
    return (x1 - x0) * (y1 - y0) * (z1 - z0)


def test_walls_are_cut_around_exactly_the_openings():
    w = WallSegment("x", 0.0, -0.06, 6.06, 0.12, -1, 2)
    openings = [Opening(0, "window", "m", 3.0, 4.1, 0.85, 2.15, math.pi / 2),
                Opening(0, "door", "d", 1.0, 2.0, 0.0, 2.05, math.pi / 2)]  # fmt: skip
    pieces = wall_boxes(w, openings, 2.6)
    holes = sum((o.hi - o.lo) * w.thickness * (o.z1 - o.z0) for o in openings)
    assert math.isclose(sum(_volume(p, z0, z1) for p, z0, z1 in pieces), _volume(w, 0.0, 2.6) - holes)
    spans = sorted((p.lo, p.hi, z0, z1) for p, z0, z1 in pieces)
    assert spans == [(-0.06, 1.0, 0.0, 2.6), (1.0, 2.0, 2.05, 2.6), (2.0, 3.0, 0.0, 2.6), (3.0, 4.1, 0.0, 0.85),
                     (3.0, 4.1, 2.15, 2.6), (4.1, 6.06, 0.0, 2.6)]  # fmt: skip
    assert wall_boxes(w, [], 2.6) == [(w, 0.0, 2.6)]


def test_a_squashed_model_fits_the_wall_and_keeps_true_normals():
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed")
    library = furniture_library("catalog", CATALOG.model_triangles)
    asset = library.mesh("Scopia#window_4x1")
    flat = squashed(asset, 0.12)
    (lo, hi), (lo0, hi0) = flat.bounds, asset.bounds
    assert math.isclose(hi[0] - lo[0], 0.12, rel_tol=1e-5) and math.isclose((hi[0] + lo[0]) / 2, (hi0[0] + lo0[0]) / 2, abs_tol=1e-6)
    assert np.allclose(lo[1:], lo0[1:]) and np.allclose(hi[1:], hi0[1:])
    for a, b in zip(asset.parts, flat.parts, strict=True):
        assert np.allclose(np.linalg.norm(b.normals, axis=1), 1.0, atol=1e-5)
        tri = b.positions[b.faces]  # each face's geometric normal agrees with its vertex normals' side
        geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        ok = np.linalg.norm(geo, axis=1) > 1e-9
        old = np.cross(*(a.positions[a.faces][:, k] - a.positions[a.faces][:, 0] for k in (1, 2)))
        assert (np.sign(np.einsum("ij,ij->i", geo, b.normals[b.faces[:, 0]]))[ok]
                == np.sign(np.einsum("ij,ij->i", old, a.normals[a.faces[:, 0]]))[ok]).mean() > 0.99  # fmt: skip


def test_a_window_is_drawn_in_its_wall(houses):
    h = houses[0]
    o = next(o for o in h.openings if o.kind == "window")
    w = h.walls[o.wall]
    mid = (o.lo + o.hi) / 2
    cx, cy = (mid, w.line) if w.axis == "x" else (w.line, mid)
    back = 1.5  # metres into the room, looking at the window's centre
    pose = Pose(cx + back * math.cos(o.facing), cy + back * math.sin(o.facing), o.facing + math.pi)
    camera = Camera(CameraIntrinsics(64, 64, math.radians(60.0)), (o.z0 + o.z1) / 2, 0.0)
    with GLRenderer(h.mesh, camera) as r:
        rgb, depth, ids = r.render(pose)
    centre = depth[28:36, 28:36]
    assert (ids[28:36, 28:36] == 0).all(), "the window is part of the structure"
    inner, outer = back - w.thickness / 2, back + w.thickness / 2
    assert (centre >= inner - 1e-3).all() and (centre <= outer + 1e-3).all(), "the glass lies in the wall's thickness"
    assert (depth[28:36, 28:36] < inner + 0.9 * w.thickness).all(), "nothing seen through it: not the outside"


def test_openings_are_drawn_at_their_own_level_of_detail():
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed")
    model = "Scopia#window_4x1"  # 1,676 triangles as made
    library = furniture_library("catalog", 1500)
    house_lod, own = library.mesh(model), library.mesh(model, OPENING_TRIANGLES)
    assert 1400 <= house_lod.num_triangles <= 1550 and OPENING_TRIANGLES * 0.9 <= own.num_triangles <= OPENING_TRIANGLES * 1.15
    assert library.mesh(model, OPENING_TRIANGLES) is own and library.mesh(model) is house_lod
    assert np.allclose(own.bounds, house_lod.bounds, atol=1e-5), "the same size at every level"
    full = furniture_library("catalog", None)
    assert full.mesh(model, OPENING_TRIANGLES).num_triangles == full.mesh(model).num_triangles == 1676


def _layout(rooms, doors):
    """The walls of hand-made ``rooms`` (with door gaps ``doors``), as generate_layout builds them."""
    from compassnav.sim.procedural.layout import Layout, _walls_on_line  # noqa: PLC0415

    walls, lintels = [], []
    for axis, lines in (("x", sorted({v for r in rooms for v in (r.y0, r.y1)})), ("y", sorted({v for r in rooms for v in (r.x0, r.x1)}))):
        for line in lines:
            w, lt = _walls_on_line(axis, line, rooms, doors, CATALOG.wall_thickness)
            walls += w
            lintels += lt
    return Layout(rooms, doors, walls, lintels, (0.0, 0.0, max(r.x1 for r in rooms), max(r.y1 for r in rooms)))


def _two_rooms():
    """A 4 m x 8 m house: a hallway (room 0, y < 4) and a living room (room 1, y > 4)."""
    from compassnav.sim.procedural.layout import Door, Room  # noqa: PLC0415

    rooms = [Room(0, "hallway", 0.0, 0.0, 4.0, 4.0), Room(1, "living_room", 0.0, 4.0, 4.0, 8.0)]
    return _layout(rooms, [Door(0, 1, "x", 4.0, 1.5, 2.5)])


def test_windows_spread_over_a_wall_keep_the_side_gap():
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed")
    from compassnav.sim.procedural.layout import Room  # noqa: PLC0415
    from compassnav.sim.procedural.openings import place_openings  # noqa: PLC0415

    library = furniture_library("catalog", CATALOG.model_triangles)
    layout = _layout([Room(0, "living_room", 0.0, 0.0, 5.87, 4.0)], [])  # two 2.5 m French windows fit the long walls
    pairs = 0
    for seed in range(40):
        openings = place_openings(np.random.default_rng(seed), layout, [], library, CATALOG.wall_height)
        _assert_apart(openings)
        pairs += sum(a.wall == b.wall and a.lo < b.lo for a in openings for b in openings)
    assert pairs > 0, "some wall holds two windows (what the test is about)"


def test_a_house_with_no_wall_free_for_a_door_has_none():
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed")
    house = generate_house(3, CATALOG)  # its hallway and living room walls are lined with furniture
    assert not [o for o in house.openings if o.kind == "door"] and [o for o in house.openings if o.kind == "window"]


def test_the_front_door_prefers_a_hallway_and_needs_a_clear_wall():
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed")
    from compassnav.sim.procedural.furniture import Placed  # noqa: PLC0415
    from compassnav.sim.procedural.openings import place_openings  # noqa: PLC0415

    library = furniture_library("catalog", CATALOG.model_triangles)
    layout = _two_rooms()

    def door(placed):
        found = [o for o in place_openings(np.random.default_rng(0), layout, placed, library, 2.6) if o.kind == "door"]
        return layout.rooms[_room_side(layout.walls[found[0].wall])[0]].kind if found else None

    assert door([]) == "hallway"
    # low cabinets along every exterior wall of the hallway, 0.4 m deep: within the door's clearance
    hall_walls = [Placed("cabinet", 0, 2.0, 0.3, 1, (0.4, 3.8, 0.5)), Placed("cabinet", 0, 0.3, 2.0, 0, (0.4, 3.8, 0.5)),
                  Placed("cabinet", 0, 3.7, 2.0, 0, (0.4, 3.8, 0.5))]  # fmt: skip
    assert door(hall_walls) == "living_room"
    living_walls = [Placed("cabinet", 1, 2.0, 7.7, 1, (0.4, 3.8, 0.5)), Placed("cabinet", 1, 0.3, 6.0, 0, (0.4, 3.8, 0.5)),
                    Placed("cabinet", 1, 3.7, 6.0, 0, (0.4, 3.8, 0.5))]  # fmt: skip
    assert door(hall_walls + living_walls) is None, "no wall has room: no front door, not one behind a cabinet"
    windows = [o for o in place_openings(np.random.default_rng(0), layout, hall_walls + living_walls, library, 2.6)]
    assert windows and all(o.z0 >= 0.5 for o in windows), "windows above the low cabinets only"
