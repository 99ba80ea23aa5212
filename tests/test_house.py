"""Property tests of the procedural house generator over 500 seeds from all three splits.

Floor plan, furniture, navigable grid and view points are checked on 500 houses
(generated without meshes, which is what makes 500 affordable); meshes are checked on a
smaller set in ``test_house_mesh.py``.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from compassnav.sim.config import HouseConfig
from compassnav.sim.procedural import (
    DISTRACTOR_CATEGORIES,
    GOAL_CATEGORIES,
    ROOM_KINDS,
    House,
    generate_house,
)
from compassnav.sim.procedural.furniture import door_clearance
from compassnav.sim.procedural.layout import MAX_SIDE
from compassnav.sim.procedural.scenes import house_seed

SEEDS = (
    [house_seed("train", i) for i in range(300)]
    + [house_seed("val", i) for i in range(100)]
    + [house_seed("test", i) for i in range(100)]
)
EPS = 1e-9
VIEW_RADIUS = 1.0
GEOMETRY_BEYOND_BOX = 0.04  # m: a primitive's handle or knob past its nominal box (view points are
# measured from the geometry's box, the one a mesh import of the house sees)
MIN_ROOM_FREE_AREA = 0.5  # m^2 navigable per room at least (a small bedroom with a bed)


@pytest.fixture(scope="module")
def houses() -> list[House]:
    return [generate_house(s, build_mesh=False) for s in SEEDS]


def _overlap(a, b) -> bool:
    return a[0] < b[2] - EPS and b[0] < a[2] - EPS and a[1] < b[3] - EPS and b[1] < a[3] - EPS


def _box(footprint: np.ndarray) -> tuple[float, float, float, float]:
    return (*footprint.min(axis=0), *footprint.max(axis=0))


def test_at_least_500_seeds(houses):
    assert len(houses) >= 500 and len({h.seed for h in houses}) == len(houses)


def test_rooms_tile_a_bounded_footprint(houses):
    for h in houses:
        assert 3 <= len(h.rooms) <= 10
        x0, y0, x1, y1 = h.bounds
        assert x1 - x0 <= MAX_SIDE + EPS and y1 - y0 <= MAX_SIDE + EPS
        assert math.isclose(sum(r.area for r in h.rooms), (x1 - x0) * (y1 - y0), rel_tol=1e-9)
        for i, a in enumerate(h.rooms):
            assert a.kind in ROOM_KINDS
            for b in h.rooms[i + 1:]:
                assert not _overlap((a.x0, a.y0, a.x1, a.y1), (b.x0, b.y0, b.x1, b.y1))
        kinds = {r.kind for r in h.rooms}
        assert {"living_room", "bedroom", "bathroom"} <= kinds
        assert sum(r.kind == "living_room" for r in h.rooms) == 1


def test_free_space_is_one_connected_component(houses):
    for h in houses:
        _, n = ndimage.label(h.navgrid.free)
        assert n == 1, f"seed {h.seed}: {n} components"


def test_every_room_is_reachable(houses):
    for h in houses:
        pts = h.navgrid.free_points()
        for r in h.rooms:
            inside = (pts[:, 0] > r.x0) & (pts[:, 0] < r.x1) & (pts[:, 1] > r.y0) & (pts[:, 1] < r.y1)
            # the agent can walk into every room, not just touch its door
            assert inside.sum() * h.navgrid.cell_size**2 >= MIN_ROOM_FREE_AREA, f"seed {h.seed}: {r.kind} blocked"


def test_doors_are_passable_and_clear(houses):
    for h in houses:
        t = h.config.wall_thickness
        for d in h.doors:
            cx, cy = d.center
            normal = np.array([0.0, 1.0]) if d.axis == "x" else np.array([1.0, 0.0])
            probes = np.array([[cx, cy], *(np.array([cx, cy]) + s * 0.5 * normal for s in (-1, 1))])
            assert h.navgrid.is_navigable(probes).all(), f"seed {h.seed}: door {d} blocked"
            clear = door_clearance(d, t)
            for o in h.objects:
                assert not _overlap(_box(o.footprint), clear), f"seed {h.seed}: {o.category} blocks door"


def test_furniture_never_intersects_walls_or_furniture(houses):
    for h in houses:
        boxes = [_box(o.footprint) for o in h.objects]
        x0, y0, x1, y1 = h.bounds
        for i, b in enumerate(boxes):
            assert b[0] >= x0 and b[1] >= y0 and b[2] <= x1 and b[3] <= y1
            for w in h.walls:
                assert not _overlap(b, w.box), f"seed {h.seed}: {h.objects[i].category} in a wall"
            for c in boxes[i + 1:]:
                assert not _overlap(b, c), f"seed {h.seed}: furniture overlaps"


def test_objects_have_contiguous_ids_known_categories_and_rooms(houses):
    for h in houses:
        assert [o.id for o in h.objects] == list(range(1, len(h.objects) + 1))
        for o in h.objects:
            assert o.category in GOAL_CATEGORIES + DISTRACTOR_CATEGORIES
            room = h.room_at(*o.position)
            assert room is not None and room.kind == o.room
            assert o.footprint.shape == (4, 2) and o.size.shape == (3,) and o.center.shape == (3,)


def _visible(h: House, start: np.ndarray, ends: np.ndarray) -> bool:
    """Independent check: a densely sampled segment to some footprint point avoids walls."""
    for end in ends:
        ts = np.linspace(0.0, 1.0, 200)[:, None]
        pts = start + ts * (end - start)
        cells = h.navgrid.world_to_cell(pts)
        if not (h.sight[cells[:, 0], cells[:, 1]] == -1).any():
            return True
    return False


def test_every_goal_object_has_view_points_near_and_visible(houses):
    for h in houses:
        for o in h.objects:
            if o.category not in GOAL_CATEGORIES:
                continue
            vp = o.view_points
            assert len(vp) >= 1, f"seed {h.seed}: {o.category} {o.id} has no view point"
            assert len(vp) <= 200
            assert h.navgrid.is_navigable(vp).all()
            b = _box(o.footprint)
            dx = np.maximum(np.maximum(b[0] - vp[:, 0], vp[:, 0] - b[2]), 0)
            dy = np.maximum(np.maximum(b[1] - vp[:, 1], vp[:, 1] - b[3]), 0)
            assert (np.hypot(dx, dy) <= VIEW_RADIUS + GEOMETRY_BEYOND_BOX).all()
        # line of sight through walls: spot-check a few view points per house
        goal = [o for o in h.objects if o.category in GOAL_CATEGORIES][:3]
        for o in goal:
            c = o.position
            ends = np.array([c, *((o.footprint + c) / 2)])
            for p in o.view_points[:: max(1, len(o.view_points) // 5)]:
                assert _visible(h, p, ends), f"seed {h.seed}: view point {p} of {o.category} behind a wall"


def test_room_type_priors_hold(houses):
    allowed = {
        "toilet": {"bathroom"}, "bathtub": {"bathroom"}, "sink": {"bathroom"},
        "bed": {"bedroom"}, "wardrobe": {"bedroom"},
        "sofa": {"living_room", "office"}, "tv_monitor": {"living_room", "bedroom", "office"},
        "counter": {"kitchen"}, "fridge": {"kitchen"},
        "desk": {"office", "bedroom"},
        "table": {"living_room", "kitchen", "dining_room"},
        "chair": {"living_room", "kitchen", "dining_room", "office", "bedroom"},
    }
    for h in houses:
        for o in h.objects:
            if o.category in allowed:
                assert o.room in allowed[o.category], f"seed {h.seed}: {o.category} in {o.room}"


def test_chairs_stand_at_tables_or_desks(houses):
    for h in houses[:100]:
        tables = [_box(o.footprint) for o in h.objects if o.category in ("table", "desk")]
        for o in h.objects_of("chair"):
            c = _box(o.footprint)
            near = [t for t in tables if _overlap(c, (t[0] - 0.2, t[1] - 0.2, t[2] + 0.2, t[3] + 0.2))]
            assert near, f"seed {h.seed}: a chair far from any table or desk"


def test_goal_and_distractor_categories_appear_often_enough(houses):
    seen = Counter(c for h in houses for c in {o.category for o in h.objects})
    share = {c: seen[c] / len(houses) for c in GOAL_CATEGORIES}
    minimum = {"chair": 0.6, "bed": 0.9, "toilet": 0.9, "sofa": 0.9, "potted_plant": 0.7, "tv_monitor": 0.55}
    for c, m in minimum.items():
        assert share[c] >= m, f"{c} appears in only {share[c]:.0%} of houses"
    assert sum(seen[c] > 0 for c in DISTRACTOR_CATEGORIES) >= 8


def test_different_seeds_give_different_houses(houses):
    signatures = {
        (len(h.rooms), tuple(round(v, 2) for r in h.rooms for v in (r.x0, r.y0, r.x1, r.y1)), len(h.objects))
        for h in houses
    }
    assert len(signatures) == len(houses)


def test_same_seed_gives_same_grid_and_objects():
    a, b = generate_house(1234, build_mesh=False), generate_house(1234, build_mesh=False)
    assert np.array_equal(a.navgrid.free, b.navgrid.free)
    assert [(o.category, tuple(o.center)) for o in a.objects] == [(o.category, tuple(o.center)) for o in b.objects]
    for oa, ob in zip(a.objects, b.objects, strict=True):
        assert np.array_equal(oa.view_points, ob.view_points)


@pytest.mark.parametrize("rooms", [3, 6, 10])
def test_room_count_follows_config(rooms):
    cfg = HouseConfig(min_rooms=rooms, max_rooms=rooms)
    for seed in range(5):
        assert len(generate_house(seed, cfg, build_mesh=False).rooms) == rooms
