"""compassnav's episode files build with habitat-lab's own classes (issue 20, item A).

habitat-lab's ``ObjectNavDatasetV1.from_json``
(``habitat-lab/habitat/datasets/object_nav/object_nav_dataset.py``) builds every goal with
``ObjectGoal(**goal)``, every view point with ``ObjectViewLocation(**view)`` and its
``AgentState(**agent_state)``, every episode with ``ObjectGoalNavEpisode(**episode)``, then
sets ``episode.goals = goals_by_category[episode.goals_key]``. Those are attrs classes, so
their ``__init__`` takes exactly their fields: an undeclared key is a TypeError, a field
without a default must be given, and ``not_none_validator`` fields must not be null. The
signatures below copy the fields (name, default, not-none) from habitat-lab's sources, read
at facebookresearch/habitat-lab:

* ``habitat-lab/habitat/core/dataset.py``: ``BaseEpisode`` (episode_id, scene_id; not
  kw_only), ``Episode`` (kw_only: scene_dataset_config, additional_obj_config_paths,
  start_position, start_rotation, info; ``_shortest_path_cache`` is ``init=False``);
* ``habitat-lab/habitat/tasks/nav/nav.py``: ``NavigationEpisode`` (goals, start_room,
  shortest_paths), ``NavigationGoal`` (position, radius);
* ``habitat-lab/habitat/tasks/nav/object_nav_task.py``: ``ObjectGoalNavEpisode``
  (object_category; ``goals_key`` = ``basename(scene_id)_object_category``), ``ObjectGoal``
  (object_id, object_name, object_name_id, object_category, room_id, room_name,
  view_points), ``ObjectViewLocation`` (agent_state, iou: both without default);
* ``habitat-lab/habitat/core/simulator.py``: ``AgentState`` (position; rotation=None).

Each dict of a file is bound to the signature (``inspect.Signature.bind``: the same
TypeErrors as the attrs ``__init__``) and the not-none fields are checked, for files of
``save_episodes`` (ObjectNav and IIN episodes; the old layout is shown to fail) and of the
scene exporter.
"""

from __future__ import annotations

import gzip
import inspect
import json
import os
from pathlib import Path

import pytest

from compassnav.sim.episode_files import EpisodeFileError, load_episodes, save_episodes
from compassnav.sim.episodes import sample_iin_episodes, sample_objectnav_episodes
from compassnav.sim.habitat_export.episodes import content_document
from compassnav.sim.procedural.house import generate_house
from compassnav.sim.types import GOAL_CATEGORIES

REQUIRED = inspect.Parameter.empty
NOT_NONE = object()  # default None with not_none_validator: must be given, not null
# (name, default) per class, base classes first, as habitat-lab's attrs classes declare them
BASE_EPISODE = [("episode_id", NOT_NONE), ("scene_id", NOT_NONE)]  # core/dataset.py BaseEpisode (positional too)
EPISODE = [("scene_dataset_config", "default"), ("additional_obj_config_paths", []),  # core/dataset.py Episode
           ("start_position", NOT_NONE), ("start_rotation", NOT_NONE), ("info", None)]
NAVIGATION_EPISODE = [("goals", NOT_NONE), ("start_room", None), ("shortest_paths", None)]  # tasks/nav/nav.py
OBJECT_GOAL_NAV_EPISODE = [("object_category", None)]  # tasks/nav/object_nav_task.py ObjectGoalNavEpisode
NAVIGATION_GOAL = [("position", NOT_NONE), ("radius", None)]  # tasks/nav/nav.py NavigationGoal (kw_only)
OBJECT_GOAL = [("object_id", NOT_NONE), ("object_name", None), ("object_name_id", None),  # object_nav_task.py
               ("object_category", None), ("room_id", None), ("room_name", None), ("view_points", None)]
OBJECT_VIEW_LOCATION = [("agent_state", REQUIRED), ("iou", REQUIRED)]  # object_nav_task.py (not kw_only)
AGENT_STATE = [("position", REQUIRED), ("rotation", None)]  # core/simulator.py AgentState (not kw_only)


def _signature(positional: list, keyword: list) -> inspect.Signature:
    def param(name, default, kind):
        return inspect.Parameter(name, kind, default=None if default is NOT_NONE else default)
    return inspect.Signature([param(n, d, inspect.Parameter.POSITIONAL_OR_KEYWORD) for n, d in positional]
                             + [param(n, d, inspect.Parameter.KEYWORD_ONLY) for n, d in keyword])


CLASSES = {
    "ObjectGoalNavEpisode": (BASE_EPISODE, EPISODE + NAVIGATION_EPISODE + OBJECT_GOAL_NAV_EPISODE),
    "ObjectGoal": ([], NAVIGATION_GOAL + OBJECT_GOAL),
    "ObjectViewLocation": (OBJECT_VIEW_LOCATION, []),
    "AgentState": (AGENT_STATE, []),
}


def construct(cls: str, data: dict) -> dict:
    """What ``cls(**data)`` does to the keys: TypeError on an undeclared or missing field,
    ValueError where a not-none field is null; the bound fields with their defaults."""
    positional, keyword = CLASSES[cls]
    bound = _signature(positional, keyword).bind(**data)  # TypeError as attrs' __init__
    bound.apply_defaults()
    for name, default in positional + keyword:
        if default is NOT_NONE and bound.arguments[name] is None:
            raise ValueError(f"{cls}: {name} must not be None")
    return dict(bound.arguments)


def from_json(doc: dict) -> list[dict]:
    """habitat-lab's ``ObjectNavDatasetV1.from_json`` on the keys: the built episodes."""
    assert set(doc["category_to_task_category_id"]) == set(doc["category_to_scene_annotation_category_id"])
    goals_by_category = {}
    for key, goals in doc["goals_by_category"].items():
        built = []
        for g in goals:
            goal = construct("ObjectGoal", g)
            views = [construct("ObjectViewLocation", v) for v in goal["view_points"]]
            for v in views:
                v["agent_state"] = construct("AgentState", v["agent_state"])
                assert len(v["agent_state"]["position"]) == 3 and len(v["agent_state"]["rotation"]) == 4
            built.append({**goal, "view_points": views})
        goals_by_category[key] = built
    episodes = []
    for raw in doc["episodes"]:
        ep = construct("ObjectGoalNavEpisode", raw)
        ep["goals"] = goals_by_category[f"{os.path.basename(ep['scene_id'])}_{ep['object_category']}"]
        assert ep["goals"] and len(ep["start_position"]) == 3 and len(ep["start_rotation"]) == 4
        episodes.append(ep)
    return episodes


def _doc(path: Path) -> dict:
    with gzip.open(path, "rt", encoding="utf-8") as f:
        return json.load(f)


@pytest.fixture(scope="module")
def house():
    return generate_house(2, build_mesh=False)


@pytest.fixture(scope="module")
def episodes(house):
    present = sorted({o.category for o in house.objects} & set(GOAL_CATEGORIES))
    scene = "procedural/val/00002"
    return (sample_objectnav_episodes(scene, house.navgrid, house.objects, 6, seed=0, categories=present)
            + sample_iin_episodes(scene, house.navgrid, house.objects, 3, seed=0, categories=present))


def test_the_emulation_refuses_what_attrs_refuses() -> None:
    goal = {"position": [0, 0, 0], "object_id": 1}
    assert construct("ObjectGoal", goal)["view_points"] is None
    with pytest.raises(TypeError):
        construct("ObjectGoal", {**goal, "compassnav": {}})
    with pytest.raises(TypeError):  # iou has no default
        construct("ObjectViewLocation", {"agent_state": {"position": [0, 0, 0]}})
    with pytest.raises(ValueError, match="object_id"):
        construct("ObjectGoal", {"position": [0, 0, 0]})
    with pytest.raises(TypeError):  # init=False
        construct("ObjectGoalNavEpisode", {"episode_id": "0", "scene_id": "s", "start_position": [0, 0, 0],
                                           "start_rotation": [0, 0, 0, 1], "goals": [], "_shortest_path_cache": 1})


def test_save_episodes_builds_with_habitat_labs_classes(tmp_path: Path, house, episodes) -> None:
    path = save_episodes(tmp_path / "eps.json.gz", episodes, {episodes[0].scene_id: house.objects})
    doc = _doc(path)
    built = from_json(doc)
    assert [e["episode_id"] for e in built] == [e.episode_id for e in episodes]
    for ep, b in zip(episodes, built, strict=True):  # habitat-lab's goal set: every instance of the category
        assert set(ep.goal_object_ids) <= {g["object_id"] for g in b["goals"]}
    # what habitat lacks is at the top, one entry per episode in order
    extras = doc["compassnav"]["episodes"]
    assert [x["episode_id"] for x in extras] == [e.episode_id for e in episodes]
    assert [x["task"] for x in extras] == [e.task for e in episodes]
    back = load_episodes(path)
    assert [(b.task, b.goal_object_ids, b.seed) for b in back] == [(e.task, e.goal_object_ids, e.seed)
                                                                   for e in episodes]
    assert any(b.goal_image_pose is not None for b in back)


def test_the_old_layout_fails_in_habitat_lab_and_still_loads(tmp_path: Path, house, episodes) -> None:
    """Version 1 put the extras inside each episode and wrote view points without iou."""
    doc = _doc(save_episodes(tmp_path / "new.json.gz", episodes, {episodes[0].scene_id: house.objects}))
    old = json.loads(json.dumps(doc))
    for raw, extra in zip(old["episodes"], old.pop("compassnav")["episodes"], strict=True):
        raw["compassnav"] = {"version": 1, **{k: v for k, v in extra.items() if k != "episode_id"}}
    for goals in old["goals_by_category"].values():
        for g in goals:
            for v in g["view_points"]:
                del v["iou"]
    with pytest.raises(TypeError):
        from_json(old)
    path = tmp_path / "old.json.gz"
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(old, f)
    back = load_episodes(path)
    assert [(b.episode_id, b.task, b.goal_object_ids, b.seed) for b in back] == [
        (e.episode_id, e.task, e.goal_object_ids, e.seed) for e in episodes]


def test_top_level_extras_must_line_up_with_the_episodes(tmp_path: Path, house, episodes) -> None:
    doc = _doc(save_episodes(tmp_path / "e.json.gz", episodes[:2], {episodes[0].scene_id: house.objects}))
    cases = {
        "swapped": lambda d: d["compassnav"]["episodes"].reverse(),
        "short": lambda d: d["compassnav"]["episodes"].pop(),
        "both": lambda d: d["episodes"][0].update(compassnav={"task": "iin"}),
    }
    for name, damage in cases.items():
        bad = json.loads(json.dumps(doc))
        damage(bad)
        path = tmp_path / f"{name}.json.gz"
        with gzip.open(path, "wt", encoding="utf-8") as f:
            json.dump(bad, f)
        with pytest.raises(EpisodeFileError, match=f"{name}.json.gz"):
            load_episodes(path)


def test_exported_content_builds_with_habitat_labs_classes(house, episodes) -> None:
    objectnav = [e for e in episodes if e.task == "objectnav"]
    doc = content_document(objectnav, house.objects, {int(o.id): 3 for o in house.objects},
                           "cnhouses/val/00002-x/x.basis.glb", "./data/scene_datasets/cnhouses/c.json",
                           house.navgrid, objectnav[0].scene_id)
    built = from_json(doc)
    assert all(e["scene_dataset_config"].endswith("c.json") for e in built)
    assert all(g["room_id"] == "3" for e in built for g in e["goals"])
    assert doc["compassnav"]["scene_id"] == objectnav[0].scene_id
