"""Episode sampling (ObjectNav, IIN), frames, and habitat json.gz round trips."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest

from compassnav.sim.config import EpisodeConfig
from compassnav.sim.episode_files import EpisodeFileError, goals_key, load_episodes, save_episodes
from compassnav.sim.episodes import (
    CATEGORY_TO_TASK_ID,
    GOAL_CATEGORIES,
    sample_iin_episodes,
    sample_objectnav_episodes,
)
from compassnav.sim.frames import (
    habitat_rotation_to_yaw,
    pose_from_habitat,
    pose_to_habitat,
    yaw_to_habitat_rotation,
)
from compassnav.sim.geodesic import DistanceField, DistanceFieldCache
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Pose, SceneObject

CELL = 0.05
SCENE = "procedural/val/00000"
VIEW_RADIUS = 1.0
HABITAT_HM3D_V2_TASK_IDS = {"chair": 0, "bed": 1, "plant": 2, "toilet": 3, "tv_monitor": 4, "sofa": 5}
"""habitat-lab's objectnav_hm3d_v2 ``category_to_task_category_id``, names as habitat spells them."""


def make_scene():
    """Two rooms joined by a 1 m door, a walled-off closet, and goal objects.

    The toilet stands in the closet (reachable only from starts in there); the tv monitor's
    view points all lie inside a wall (unreachable from anywhere).
    """
    free = np.zeros((100, 160), dtype=bool)  # 8 m x 5 m
    free[2:98, 2:78] = True  # room A, x 0.1..3.9
    free[2:98, 82:128] = True  # room B, x 4.1..6.4
    free[40:60, 78:82] = True  # door
    free[2:98, 132:158] = True  # closet, x 6.6..7.9: walled off
    grid = NavigableGrid(free=free, origin=(0.0, 0.0), cell_size=CELL)
    specs = [
        (1, "chair", (1.0, 1.0)),
        (2, "chair", (3.0, 4.0)),
        (3, "bed", (5.5, 4.0)),
        (4, "toilet", (7.6, 2.5)),
        (5, "table", (2.0, 2.5)),
        (6, "sofa", (5.0, 1.0)),
    ]
    objects = []
    fp = grid.free_points()
    for oid, cat, (x, y) in specs:
        near = fp[np.hypot(fp[:, 0] - x, fp[:, 1] - y) <= VIEW_RADIUS]
        objects.append(
            SceneObject(
                id=oid,
                category=cat,
                center=np.array([x, y, 0.4]),
                size=np.array([0.5, 0.5, 0.8]),
                yaw=0.0,
                room="room",
                view_points=near[::7],
            )
        )
    in_wall = np.array([[4.0, 1.0], [4.0, 1.2], [6.5, 3.0]])
    objects.append(
        SceneObject(
            id=7,
            category="tv_monitor",
            center=np.array([4.0, 1.1, 1.0]),
            size=np.array([0.1, 0.8, 0.5]),
            yaw=0.0,
            room="room",
            view_points=in_wall,
        )
    )
    return grid, objects


@pytest.fixture(scope="module")
def scene():
    return make_scene()


def test_objectnav_sampling_constraints(scene):
    grid, objects = scene
    cfg = EpisodeConfig(min_geodesic_m=1.5, max_geodesic_m=6.0)
    eps = sample_objectnav_episodes(SCENE, grid, objects, 40, seed=0, config=cfg)
    assert len(eps) == 40
    assert len({e.episode_id for e in eps}) == 40
    by_cat = {o.category: [] for o in objects}
    for o in objects:
        by_cat[o.category].append(o)
    seen = set()
    for e in eps:
        assert e.task == "objectnav" and e.scene_id == SCENE
        assert grid.is_navigable(e.start.position[None])[0]
        assert -math.pi < e.start.yaw <= math.pi
        assert cfg.min_geodesic_m <= e.geodesic_distance <= cfg.max_geodesic_m
        assert e.goal_category in GOAL_CATEGORIES and e.goal_category != "tv_monitor"
        if e.goal_category == "toilet":
            assert e.start.x > 6.6  # only closet starts reach the closet's toilet
        insts = by_cat[e.goal_category]
        assert e.goal_object_ids == tuple(o.id for o in insts)
        np.testing.assert_array_equal(
            e.goal_view_points, np.concatenate([o.view_points for o in insts])
        )
        field = DistanceField(grid, e.goal_view_points)
        assert e.geodesic_distance == pytest.approx(field.lookup(e.start.position[None])[0])
        assert e.euclidean_distance == pytest.approx(
            np.min(np.hypot(*(e.goal_view_points - e.start.position).T))
        )
        assert e.euclidean_distance <= e.geodesic_distance + 1e-6
        seen.add(e.goal_category)
    assert seen >= {"chair", "bed", "sofa"}


def _start_goal_distances(grid, e):
    geo = DistanceField(grid, e.goal_view_points).lookup(e.start.position[None])[0]
    euc = np.min(np.hypot(*(e.goal_view_points - e.start.position).T))
    return geo, euc


def test_no_episode_starts_inside_the_success_radius(scene):
    """Success is min(geodesic, Euclidean) < success distance: a start just behind the wall
    from the sofa's view points (Euclidean < 1 m, geodesic several metres round by the door)
    is in the geodesic band but already "successful", so the sampler must reject it."""
    grid, objects = scene
    sofa = next(o for o in objects if o.category == "sofa")
    fp = grid.free_points()
    field = DistanceField(grid, sofa.view_points)
    geo = field.lookup(fp)
    euc = np.min(np.hypot(fp[:, None, 0] - sofa.view_points[:, 0], fp[:, None, 1] - sofa.view_points[:, 1]), axis=1)
    cfg = EpisodeConfig(min_geodesic_m=0.5, max_geodesic_m=30.0)
    through_wall = (geo >= cfg.min_geodesic_m) & (euc < 1.0)
    assert through_wall.mean() > 0.01, "scene no longer has in-band starts within 1 m through a wall"
    for success in (1.0, 2.0):
        for sampler in (sample_objectnav_episodes, sample_iin_episodes):
            eps = sampler(SCENE, grid, objects, 300, seed=4, config=cfg, categories=["sofa"], success_distance=success)
            for e in eps:
                geo_e, euc_e = _start_goal_distances(grid, e)
                assert min(geo_e, euc_e) >= success, e.episode_id
                assert e.euclidean_distance == pytest.approx(euc_e)


def test_a_passed_cache_is_used_even_when_empty(scene):
    """``DistanceFieldCache`` has ``__len__``: an empty one is falsy and must not be replaced."""
    grid, objects = scene
    cache = DistanceFieldCache()
    sample_objectnav_episodes(SCENE, grid, objects, 5, seed=0, cache=cache)
    built = cache.misses
    assert built == len(cache) > 0 and cache.hits == 0
    sample_iin_episodes(SCENE, grid, objects, 5, seed=0, cache=cache, categories=["bed"])  # one instance: same set
    assert cache.misses == built and cache.hits == 1


def test_sampling_is_deterministic_per_seed(scene):
    grid, objects = scene
    a = sample_objectnav_episodes(SCENE, grid, objects, 10, seed=5)
    b = sample_objectnav_episodes(SCENE, grid, objects, 10, seed=5, cache=DistanceFieldCache())
    c = sample_objectnav_episodes(SCENE, grid, objects, 10, seed=6)
    assert [(e.start, e.goal_category, e.geodesic_distance) for e in a] == [
        (e.start, e.goal_category, e.geodesic_distance) for e in b
    ]
    assert [e.start for e in a] != [e.start for e in c]


def test_category_restriction_and_bad_categories(scene):
    grid, objects = scene
    eps = sample_objectnav_episodes(SCENE, grid, objects, 5, seed=1, categories=["bed"])
    assert {e.goal_category for e in eps} == {"bed"}
    with pytest.raises(ValueError, match="'lamp'"):
        sample_objectnav_episodes(SCENE, grid, objects, 5, seed=1, categories=["chair", "lamp"])
    with pytest.raises(ValueError, match="'table'"):
        sample_iin_episodes(SCENE, grid, objects, 5, seed=1, categories=["table"])
    with pytest.raises(ValueError, match="none of the goal categories"):
        sample_objectnav_episodes(SCENE, grid, objects, 5, seed=1, categories=["potted_plant"])
    with pytest.raises(ValueError, match="no goal reachable"):
        sample_objectnav_episodes(SCENE, grid, objects, 5, seed=1, categories=["tv_monitor"])
    with pytest.raises(ValueError, match="found only"):
        sample_objectnav_episodes(
            SCENE,
            grid,
            objects,
            5,
            seed=1,
            config=EpisodeConfig(min_geodesic_m=25.0, max_geodesic_m=30.0),
        )


def test_iin_goal_pose_faces_the_instance(scene):
    grid, objects = scene
    by_id = {o.id: o for o in objects}
    eps = sample_iin_episodes(SCENE, grid, objects, 30, seed=2)
    assert len({e.goal_object_ids for e in eps}) >= 3
    for e in eps:
        assert e.task == "iin" and len(e.goal_object_ids) == 1
        obj = by_id[e.goal_object_ids[0]]
        np.testing.assert_array_equal(e.goal_view_points, obj.view_points)
        gp = e.goal_image_pose
        assert gp is not None
        assert any(np.allclose([gp.x, gp.y], vp) for vp in obj.view_points)
        to_obj = obj.position - gp.position
        assert np.dot(gp.heading, to_obj / np.linalg.norm(to_obj)) == pytest.approx(1.0, abs=1e-9)
        assert 1.5 <= e.geodesic_distance <= 30.0


def test_frames_conversions():
    # Our +x (yaw 0) is habitat's +x; our +y is habitat's -z (habitat's default forward).
    assert pose_to_habitat(Pose(1.0, 2.0, 0.0))[0] == [1.0, 0.0, -2.0]
    np.testing.assert_allclose(yaw_to_habitat_rotation(math.pi / 2), [0, 0, 0, 1], atol=1e-15)
    for yaw in np.linspace(-math.pi + 1e-9, math.pi, 25):
        q = yaw_to_habitat_rotation(yaw)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert math.cos(habitat_rotation_to_yaw(q) - yaw) == pytest.approx(1.0, abs=1e-14)
        p = pose_from_habitat(*pose_to_habitat(Pose(0.3, -1.7, yaw)))
        assert (p.x, p.y) == (0.3, -1.7)
    # A slightly tilted third-party quaternion still gives its ground heading.
    tilt = np.array([0.01, math.sin(0.4), 0.0, math.cos(0.4)])
    assert habitat_rotation_to_yaw(tilt) == pytest.approx(0.8 + math.pi / 2, abs=1e-3)
    with pytest.raises(ValueError):
        habitat_rotation_to_yaw([0, 0, 0, 0])


def test_json_gz_round_trip_and_habitat_layout(tmp_path, scene):
    grid, objects = scene
    eps = sample_objectnav_episodes(SCENE, grid, objects, 6, seed=3) + sample_iin_episodes(
        SCENE, grid, objects, 6, seed=3
    )
    path = save_episodes(tmp_path / "sub" / "eps.json.gz", eps, {SCENE: objects})
    doc = json.loads(gzip.open(path, "rt").read())
    assert set(doc) >= {"episodes", "goals_by_category", "category_to_task_category_id"}
    assert doc["category_to_task_category_id"] == HABITAT_HM3D_V2_TASK_IDS
    assert set(CATEGORY_TO_TASK_ID) == set(GOAL_CATEGORIES)
    raw = doc["episodes"][0]
    assert set(raw) >= {
        "episode_id",
        "scene_id",
        "start_position",
        "start_rotation",
        "object_category",
        "info",
        "goals",
    }
    assert len(raw["start_position"]) == 3 and len(raw["start_rotation"]) == 4
    assert set(raw["info"]) >= {"geodesic_distance", "euclidean_distance"}
    goal = doc["goals_by_category"][goals_key(SCENE, raw["object_category"])][0]
    assert set(goal) >= {"object_id", "object_category", "position", "view_points"}
    assert set(goal["view_points"][0]["agent_state"]) == {"position", "rotation"}
    back = load_episodes(path)
    assert len(back) == len(eps)
    for a, b in zip(eps, back, strict=True):
        assert (a.episode_id, a.scene_id, a.task, a.goal_category, a.goal_object_ids, a.seed) == (
            b.episode_id,
            b.scene_id,
            b.task,
            b.goal_category,
            b.goal_object_ids,
            b.seed,
        )
        assert (a.start.x, a.start.y) == (b.start.x, b.start.y)
        assert b.start.yaw == pytest.approx(a.start.yaw, abs=1e-12)
        np.testing.assert_array_equal(a.goal_view_points, b.goal_view_points)
        assert (a.geodesic_distance, a.euclidean_distance) == (
            b.geodesic_distance,
            b.euclidean_distance,
        )
        if a.goal_image_pose is None:
            assert b.goal_image_pose is None
        else:
            assert (a.goal_image_pose.x, a.goal_image_pose.y) == (
                b.goal_image_pose.x,
                b.goal_image_pose.y,
            )
            assert b.goal_image_pose.yaw == pytest.approx(a.goal_image_pose.yaw, abs=1e-12)


def test_plain_habitat_file_without_extension_loads(tmp_path, scene):
    _, objects = scene
    grid, _ = scene
    ep = sample_objectnav_episodes(SCENE, grid, objects, 1, seed=0, categories=["chair"])[0]
    path = save_episodes(tmp_path / "e.json.gz", [ep], {SCENE: objects})
    doc = json.loads(gzip.open(path, "rt").read())
    del doc["compassnav"]
    with gzip.open(path, "wt") as f:
        json.dump(doc, f)
    (back,) = load_episodes(path)
    assert back.task == "objectnav" and back.goal_object_ids == ep.goal_object_ids
    np.testing.assert_array_equal(back.goal_view_points, ep.goal_view_points)


def test_bad_files_name_file_and_problem(tmp_path, scene):
    grid, objects = scene
    missing = tmp_path / "nope.json.gz"
    with pytest.raises(EpisodeFileError, match="nope.json.gz.*does not exist"):
        load_episodes(missing)
    plain = tmp_path / "plain.json.gz"
    plain.write_text("{}")
    with pytest.raises(EpisodeFileError, match="plain.json.gz.*not gzip"):
        load_episodes(plain)
    broken = tmp_path / "broken.json.gz"
    with gzip.open(broken, "wt") as f:
        f.write("{not json")
    with pytest.raises(EpisodeFileError, match="broken.json.gz.*not valid JSON"):
        load_episodes(broken)
    empty = tmp_path / "empty.json.gz"
    with gzip.open(empty, "wt") as f:
        json.dump({"foo": 1}, f)
    with pytest.raises(EpisodeFileError, match="no 'episodes' list"):
        load_episodes(empty)
    ep = sample_objectnav_episodes(SCENE, grid, objects, 1, seed=0)[0]
    path = save_episodes(tmp_path / "e.json.gz", [ep], {SCENE: objects})
    doc = json.loads(gzip.open(path, "rt").read())
    del doc["episodes"][0]["start_rotation"]
    with gzip.open(path, "wt") as f:
        json.dump(doc, f)
    with pytest.raises(EpisodeFileError, match="e.json.gz.*missing key 'start_rotation'"):
        load_episodes(path)
    with pytest.raises(ValueError, match="no objects given"):
        save_episodes(tmp_path / "x.json.gz", [ep], {})


def test_episodes_on_a_real_house(tmp_path):
    import compassnav.sim.procedural.house as house_mod
    house = house_mod.generate_house(2, build_mesh=False)
    present = sorted({o.category for o in house.objects} & set(GOAL_CATEGORIES))
    eps = sample_objectnav_episodes(
        SCENE, house.navgrid, house.objects, 8, seed=0, categories=present
    )
    iin = sample_iin_episodes(SCENE, house.navgrid, house.objects, 4, seed=0, categories=present)
    for e in eps + iin:
        assert house.navgrid.is_navigable(e.start.position[None])[0]
        assert 1.5 <= e.geodesic_distance <= 30.0
    many = sample_objectnav_episodes(SCENE, house.navgrid, house.objects, 400, seed=1, categories=present)
    # without the Euclidean check ~2.5% of starts were within 1 m of a view point through a wall
    assert min(min(e.geodesic_distance, e.euclidean_distance) for e in many) >= 1.0
    back = load_episodes(save_episodes(tmp_path / "h.json.gz", eps + iin, {SCENE: house.objects}))
    assert [e.episode_id for e in back] == [e.episode_id for e in eps + iin]


def test_episode_sets_share_the_task_list_of_episodes():
    from compassnav.sim import episodes
    from compassnav.sim.procedural import episode_sets

    assert episode_sets.TASKS is episodes.TASKS


@pytest.mark.parametrize("key", ["compassnav", "info"])
@pytest.mark.parametrize("bad", [["objectnav"], "iin", 3])
def test_non_object_extension_names_file_and_episode(tmp_path, scene, key, bad):
    grid, objects = scene
    ep = sample_objectnav_episodes(SCENE, grid, objects, 1, seed=0)[0]
    path = save_episodes(tmp_path / "ext.json.gz", [ep], {SCENE: objects})
    doc = json.loads(gzip.open(path, "rt").read())
    doc["episodes"][0][key] = bad
    with gzip.open(path, "wt") as f:
        json.dump(doc, f)
    with pytest.raises(EpisodeFileError, match=rf"ext\.json\.gz.*episode '{ep.episode_id}'.*'{key}'"):
        load_episodes(path)


def _with_plant(scene):
    """The test scene plus a potted plant in room A."""
    grid, objects = scene
    fp = grid.free_points()
    x, y = 2.0, 4.0
    plant = SceneObject(
        id=8,
        category="potted_plant",
        center=np.array([x, y, 0.3]),
        size=np.array([0.4, 0.4, 0.6]),
        yaw=0.0,
        room="room",
        view_points=fp[np.hypot(fp[:, 0] - x, fp[:, 1] - y) <= VIEW_RADIUS][::7],
    )
    return grid, [*objects, plant]


def test_files_use_habitat_category_names(tmp_path, scene):
    grid, objects = _with_plant(scene)
    (ep,) = sample_objectnav_episodes(SCENE, grid, objects, 1, seed=0, categories=["potted_plant"])
    path = save_episodes(tmp_path / "plant.json.gz", [ep], {SCENE: objects})
    text = gzip.open(path, "rt").read()
    assert "potted_plant" not in text
    doc = json.loads(text)
    assert doc["episodes"][0]["object_category"] == "plant"
    (goal,) = doc["goals_by_category"][goals_key(SCENE, "plant")]
    assert (goal["object_category"], goal["object_name"]) == ("plant", "plant_8")
    assert doc["category_to_scene_annotation_category_id"] == HABITAT_HM3D_V2_TASK_IDS
    (back,) = load_episodes(path)
    assert (back.goal_category, back.goal_object_ids) == ("potted_plant", (8,))
    np.testing.assert_array_equal(back.goal_view_points, ep.goal_view_points)


def _plain_habitat_doc(category: str, goal: SceneObject) -> dict:
    """A file as habitat's ObjectNav HM3D v2 writes it: no compassnav key, habitat names."""
    vp = goal.view_points[0]
    return {
        "episodes": [
            {
                "episode_id": "0",
                "scene_id": SCENE,
                "start_position": [1.0, 0.0, -1.0],
                "start_rotation": [0.0, 0.0, 0.0, 1.0],
                "object_category": category,
                "info": {"geodesic_distance": 3.0, "euclidean_distance": 2.0},
                "goals": [],
                "start_room": None,
                "shortest_paths": None,
            }
        ],
        "goals_by_category": {
            goals_key(SCENE, category): [
                {
                    "object_id": goal.id,
                    "object_category": category,
                    "position": [goal.center[0], goal.center[2], -goal.center[1]],
                    "view_points": [
                        {"agent_state": {"position": [vp[0], 0.0, -vp[1]], "rotation": [0, 0, 0, 1]}}
                    ],
                }
            ]
        },
        "category_to_task_category_id": HABITAT_HM3D_V2_TASK_IDS,
    }


@pytest.mark.parametrize("name", ["plant", "potted_plant"])
def test_plain_habitat_plant_file_loads(tmp_path, scene, name):
    _, objects = _with_plant(scene)
    plant = objects[-1]
    path = tmp_path / "habitat.json.gz"
    with gzip.open(path, "wt") as f:
        json.dump(_plain_habitat_doc(name, plant), f)
    (ep,) = load_episodes(path)
    assert (ep.task, ep.goal_category, ep.goal_object_ids) == ("objectnav", "potted_plant", (8,))
    assert (ep.start.x, ep.start.y) == (1.0, 1.0)
    np.testing.assert_allclose(ep.goal_view_points, plant.view_points[:1])


@pytest.mark.parametrize("name", ["lamp", "table", "Plant", "tv"])
def test_unknown_category_in_file_is_rejected(tmp_path, scene, name):
    _, objects = _with_plant(scene)
    path = tmp_path / "odd.json.gz"
    with gzip.open(path, "wt") as f:
        json.dump(_plain_habitat_doc(name, objects[-1]), f)
    with pytest.raises(EpisodeFileError, match=rf"odd\.json\.gz.*unknown object category '{name}'"):
        load_episodes(path)


def test_goals_are_keyed_like_habitat_lab_and_basenames_must_not_collide(tmp_path):
    """habitat-lab looks goals up under ``basename(scene_id)_<category>``."""
    assert goals_key("procedural/val/00003", "plant") == "00003_plant"
    from compassnav.sim.procedural.episode_sets import sample_episode_set

    val, objs_val = sample_episode_set("objectnav", "val", 1, seed=0, num_scenes=1)
    test, objs_test = sample_episode_set("objectnav", "test", 1, seed=0, num_scenes=1)
    with pytest.raises(ValueError, match="share a basename"):
        save_episodes(tmp_path / "mixed.json.gz", val + test, {**objs_val, **objs_test})
