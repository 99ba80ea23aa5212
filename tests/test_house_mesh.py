"""House meshes (determinism, instance ids, geometry sanity) and bad generator inputs."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from compassnav.sim.config import HouseConfig
from compassnav.sim.mesh import Material
from compassnav.sim.procedural import GOAL_CATEGORIES, generate_house
from compassnav.sim.procedural.models import BUILDERS, build_model
from compassnav.sim.procedural.primitives import box, cone, cylinder, sphere, tri_normals
from compassnav.sim.procedural.scenes import house_seed

SMALL_RES_FACTOR = 16  # 120x67: the default view, small enough for CPU ray casting in tests
MESH_SEEDS = [0, 1, 2, 3, 17, 99, house_seed("val", 3), house_seed("test", 7)]
MIN_TRIANGLES, MAX_TRIANGLES = 1_000, 25_000


@pytest.fixture(scope="module")
def houses():
    return [generate_house(s) for s in MESH_SEEDS]


def test_same_seed_same_mesh_digest(houses):
    for h in houses[:4]:
        assert generate_house(h.seed).mesh.digest() == h.mesh.digest()


def test_different_seeds_different_meshes(houses):
    assert len({h.mesh.digest() for h in houses}) == len(houses)


def test_mesh_arrays_are_consistent(houses):
    for h in houses:
        m = h.mesh
        assert MIN_TRIANGLES <= m.num_triangles <= MAX_TRIANGLES
        v = len(m.positions)
        assert m.positions.dtype == np.float32 and m.normals.shape == (v, 3) and m.colors.dtype == np.uint8
        assert m.instance.shape == (v,) and m.material.shape == (v,) and m.faces.max() < v
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-4)
        tris = m.positions[m.faces].astype(np.float64)
        n = tri_normals(tris)
        assert (np.einsum("ij,ij->i", n, m.normals[m.faces[:, 0]]) > 0).all(), "winding disagrees with normals"
        for k in range(3):  # instance and material are constant over each triangle
            assert np.array_equal(m.instance[m.faces[:, k]], m.instance[m.faces[:, 0]])
            assert np.array_equal(m.material[m.faces[:, k]], m.material[m.faces[:, 0]])


def test_instance_ids_match_objects(houses):
    for h in houses:
        ids = set(np.unique(h.mesh.instance).tolist())
        assert ids == {0} | {o.id for o in h.objects}


def test_mesh_stays_inside_the_house(houses):
    for h in houses:
        x0, y0, x1, y1 = h.bounds
        t = h.config.wall_thickness
        p = h.mesh.positions
        assert p[:, 0].min() >= x0 - t - 1e-4 and p[:, 0].max() <= x1 + t + 1e-4
        assert p[:, 1].min() >= y0 - t - 1e-4 and p[:, 1].max() <= y1 + t + 1e-4
        assert p[:, 2].min() >= -1e-5 and p[:, 2].max() <= h.config.wall_height + 1e-4


def test_objects_meshes_match_their_footprints(houses):
    for h in houses:
        for o in h.objects:
            p = h.mesh.positions[h.mesh.instance == o.id]
            lo, hi = o.footprint.min(axis=0), o.footprint.max(axis=0)
            # parts may overhang a little (handles, mirrors, pillows), never much
            assert (p[:, :2] >= lo - 0.05).all() and (p[:, :2] <= hi + 0.05).all(), o.category
            assert p[:, 2].max() <= o.size[2] + 0.25, o.category  # taps rise above a basin's rim


def test_floors_ceiling_and_materials(houses):
    for h in houses:
        m = h.mesh
        structure = m.instance == 0
        mats = set(np.unique(m.material[structure]).tolist())
        assert Material.PLASTER in mats
        z = m.positions[:, 2]
        ceiling = structure & np.isclose(z, h.config.wall_height) & (m.normals[:, 2] < -0.99)
        floor = structure & np.isclose(z, 0.0) & (m.normals[:, 2] > 0.99)
        assert ceiling.any() and floor.any()
        kinds_with_tile = {r.kind for r in h.rooms} & {"bathroom", "kitchen"}
        if kinds_with_tile:
            assert Material.TILE in set(np.unique(m.material[floor]).tolist())
        screens = {int(i) for i in np.unique(m.instance[m.material == Material.SCREEN])}
        assert screens == {o.id for o in h.objects if o.category == "tv_monitor"}


def test_appearance_varies_per_instance():
    colors, sizes = {c: set() for c in GOAL_CATEGORIES}, {c: set() for c in GOAL_CATEGORIES}
    for seed in range(12):
        h = generate_house(seed)
        for o in h.objects:
            if o.category in colors:
                tri_colors = h.mesh.colors[h.mesh.instance == o.id]
                colors[o.category].add(tuple(tri_colors.mean(axis=0).round().astype(int)))
                sizes[o.category].add(tuple(o.size))
    for c in GOAL_CATEGORIES:
        assert len(colors[c]) >= 3 and len(sizes[c]) >= 3, c


@pytest.mark.parametrize("model", sorted(BUILDERS))
def test_every_model_builds_closed_outward_parts(model):
    parts = build_model(model, np.random.default_rng(0), (0.6, 0.8, 1.0))
    assert 12 <= parts.num_triangles <= 1_000
    mesh = parts.to_mesh(5, yaw=0.7, offset=(1.0, 2.0, 0.0))
    assert (mesh.instance == 5).all() and mesh.positions[:, 2].min() >= -1e-6


def test_primitives_are_outward_and_nondegenerate():
    for tris, centre in (
        (box((0, 0, 0), (1, 2, 3)), (0, 0, 0)),
        (cylinder(0, 0, 0, 0.5, 1.0), (0, 0, 0.5)),
        (cone(0, 0, 0, 0.5, 1.0), (0, 0, 0.3)),
        (sphere((0, 0, 1), 0.5), (0, 0, 1)),
    ):
        n = tri_normals(tris)
        assert (np.linalg.norm(n, axis=1) > 1e-9).all()
        assert (np.einsum("ij,ij->i", n, tris.mean(axis=1) - np.array(centre)) > 0).all()


def test_unknown_model_is_named():
    with pytest.raises(ValueError, match="'throne'"):
        build_model("throne", np.random.default_rng(0), (1, 1, 1))


@pytest.mark.parametrize("seed", [-1, 2**63, 2**70])
def test_out_of_range_seed_is_named(seed):
    with pytest.raises(ValueError, match=str(seed)):
        generate_house(seed)


@pytest.mark.parametrize("seed", ["3", 3.0, True, None])
def test_non_integer_seed_is_rejected(seed):
    with pytest.raises(ValueError, match="integer"):
        generate_house(seed)  # type: ignore[arg-type]


def test_largest_seed_works():
    h = generate_house(2**63 - 1, build_mesh=False)
    assert h.seed == 2**63 - 1 and h.objects


def test_bad_config_values_are_named():
    with pytest.raises(ValidationError, match=r"min_rooms \(8\) must not exceed max_rooms \(5\)"):
        HouseConfig(min_rooms=8, max_rooms=5)  # caught when the config is built
    with pytest.raises(ValueError, match="min_rooms=8"):  # and by the generator for unvalidated configs
        generate_house(0, HouseConfig.model_construct(min_rooms=8, max_rooms=5))
    with pytest.raises(ValidationError, match="min_rooms"):
        HouseConfig(min_rooms=2)
    with pytest.raises(ValidationError, match="rooms_count"):
        HouseConfig(rooms_count=4)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="HouseConfig"):
        generate_house(0, {"min_rooms": 3})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"grid_cell": 0.0}, "grid_cell"),
        ({"grid_cell": 2.0}, "grid_cell"),
        ({"agent_radius": -0.1}, "agent_radius"),
        ({"agent_radius": 0.6}, "agent_radius"),
        ({"view_point_radius": 0.0}, "view_point_radius"),
        ({"max_view_points": 0}, "max_view_points"),
    ],
)
def test_bad_generator_arguments_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        generate_house(0, **kwargs)


def test_view_point_cap_and_radius_are_honoured():
    h = generate_house(5, build_mesh=False, max_view_points=7, view_point_radius=0.6)
    goal = [o for o in h.objects if o.category in GOAL_CATEGORIES]
    assert goal and all(1 <= len(o.view_points) <= 7 for o in goal)


def test_same_seed_same_rendered_frame():
    """The issue's determinism contract end to end: same seed -> same pixels."""
    import math

    import embreex  # noqa: F401

    from compassnav.sim.config import SimConfig
    from compassnav.sim.procedural.renderer import make_renderer
    from compassnav.sim.types import Pose

    # the default view, whose camera height the house's view points were computed for
    camera = SimConfig.model_validate({"camera": {"res_factor": SMALL_RES_FACTOR}}).camera.camera()
    frames = []
    for _ in range(2):
        h = generate_house(11)
        obj = next(o for o in h.objects if o.category in GOAL_CATEGORIES)
        vp = obj.view_points[0]
        pose = Pose(float(vp[0]), float(vp[1]), math.atan2(obj.position[1] - vp[1], obj.position[0] - vp[0]))
        renderer = make_renderer(h.mesh, camera, "ray")
        try:
            frames.append(renderer.render(pose))
        finally:
            renderer.close()
    for a, b in zip(frames[0], frames[1], strict=True):
        assert np.array_equal(a, b)
    assert (frames[0][2] == obj.id).any(), "the goal object is visible from its view point"


def test_goal_objects_show_up_in_frames_rendered_from_their_view_points():
    """3-D cross-check of the 2-D line-of-sight view points: facing the object from a view
    point, the rendered instance mask contains it."""
    import math

    import embreex  # noqa: F401

    from compassnav.sim.config import SimConfig
    from compassnav.sim.procedural.renderer import make_renderer
    from compassnav.sim.types import Pose

    # the default view, whose camera height the house's view points were computed for
    camera = SimConfig.model_validate({"camera": {"res_factor": SMALL_RES_FACTOR}}).camera.camera()
    for seed in (0, 1, 2):
        h = generate_house(seed)
        renderer = make_renderer(h.mesh, camera, "ray")
        try:
            for o in h.objects:
                if o.category not in GOAL_CATEGORIES:
                    continue
                for vp in o.view_points[:: max(1, len(o.view_points) // 3)]:
                    yaw = math.atan2(o.position[1] - vp[1], o.position[0] - vp[0])
                    _, _, inst = renderer.render(Pose(float(vp[0]), float(vp[1]), yaw))
                    assert (inst == o.id).sum() >= 3, f"seed {seed}: {o.category} {o.id} unseen from {vp}"
        finally:
            renderer.close()


def test_goal_view_points_of_a_category():
    h = generate_house(0, build_mesh=False)
    toilets = h.objects_of("toilet")
    assert len(h.goal_view_points("toilet")) == sum(len(o.view_points) for o in toilets)
    with pytest.raises(ValueError, match="'table'"):
        h.goal_view_points("table")
