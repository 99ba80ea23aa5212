"""An exported scene's ObjectNav episodes in habitat-lab's ``ObjectNav-v1`` layout.

habitat-lab (``habitat/datasets/object_nav/object_nav_dataset.py``) reads a split as
``<split>/<split>.json.gz`` (category maps, no episodes) plus one
``<split>/content/<scene>.json.gz`` per scene, and builds each episode with
``ObjectGoalNavEpisode(**episode)``, each goal with ``ObjectGoal(**goal)`` and each view
point with ``ObjectViewLocation(**view_point)``: attrs classes, so a key they do not
declare is a TypeError and a key they require (``iou``) must be present. So episodes and
goals here carry exactly habitat's keys; what compassnav adds (task, seed, the project's
scene id) sits in a top-level ``"compassnav"`` entry, which ``from_json`` never reads.

Episodes resolve their goals through ``goals_by_category["<scene basename>_<category>"]``
(``ObjectGoalNavEpisode.goals_key``); positions and rotations are habitat's y-up ones
(:mod:`compassnav.sim.frames`), heights from the floor (0). ``iou`` is null: compassnav's
view points are where the object is seen (its sight grid), not measured by overlap,
and habitat-lab types it ``Optional[float]``. compassnav's own reader
(:func:`compassnav.sim.episode_files.load_episodes`) loads a content file as it is.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path, PurePosixPath

import numpy as np

from compassnav.sim.episode_files import goals_key, to_habitat_category
from compassnav.sim.episodes import CATEGORY_TO_TASK_ID, facing_yaw
from compassnav.sim.frames import pose_to_habitat, to_habitat_position, yaw_to_habitat_rotation
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Episode, SceneObject

FORMAT_VERSION = 1


def category_maps() -> dict[str, dict[str, int]]:
    """habitat's ``category_to_task_category_id`` and ``category_to_scene_annotation_category_id``
    (habitat's names; the HM3D v2 ids)."""
    ids = {to_habitat_category(c): i for c, i in CATEGORY_TO_TASK_ID.items()}
    return {"category_to_task_category_id": ids, "category_to_scene_annotation_category_id": dict(ids)}


def goal_entry(obj: SceneObject, region: int) -> dict:
    """One ``ObjectGoal``: the object's centre, its view points facing it."""
    category = to_habitat_category(obj.category)
    vps = np.asarray(obj.view_points, dtype=np.float64).reshape(-1, 2)
    return {
        "position": to_habitat_position(obj.position, float(obj.center[2])),
        "radius": None,
        "object_id": int(obj.id),
        "object_name": f"{category}_{int(obj.id)}",
        "object_name_id": None,
        "object_category": category,
        "room_id": None if region < 0 else str(region),
        "room_name": obj.room,
        "view_points": [
            {"agent_state": {"position": to_habitat_position(vp),
                             "rotation": yaw_to_habitat_rotation(facing_yaw(vp, obj.position))},
             "iou": None}
            for vp in vps
        ],
    }


def _closest_goal(ep: Episode, goals: list[SceneObject], navgrid: NavigableGrid, cache: DistanceFieldCache) -> int:
    """The goal instance nearest the start by geodesic distance (habitat's ``closest_goal_object_id``)."""
    start = np.array([[ep.start.x, ep.start.y]])
    best, best_d = int(goals[0].id), np.inf
    for obj in goals:
        d = float(cache.get(navgrid, np.asarray(obj.view_points, np.float64).reshape(-1, 2)).lookup(start)[0])
        if d < best_d:
            best, best_d = int(obj.id), d
    return best


def content_document(
    episodes: list[Episode], objects: list[SceneObject], regions: dict[int, int], habitat_scene_id: str,
    scene_dataset_config: str, navgrid: NavigableGrid, compassnav_scene_id: str,
) -> dict:
    """One scene's content file: its episodes (``scene_id`` = ``habitat_scene_id``, the
    path under habitat's ``scenes_dir``) and the goals of the categories they ask for."""
    goals_by_category: dict[str, list[dict]] = {}
    cache = DistanceFieldCache()
    out, extra = [], []
    for ep in episodes:
        category = to_habitat_category(ep.goal_category)
        goals = [o for o in objects if int(o.id) in set(ep.goal_object_ids)]
        if not goals:
            raise ValueError(f"episode {ep.episode_id!r}: none of its goal objects {list(ep.goal_object_ids)} in the scene")
        key = goals_key(habitat_scene_id, category)
        entries = goals_by_category.setdefault(key, [goal_entry(o, regions.get(int(o.id), -1)) for o in goals])
        if {g["object_id"] for g in entries} != {int(o.id) for o in goals}:
            raise ValueError(f"episode {ep.episode_id!r}: its goals differ from the other {category!r} episodes'")
        position, rotation = pose_to_habitat(ep.start)
        out.append({
            "episode_id": ep.episode_id,
            "scene_id": habitat_scene_id,
            "scene_dataset_config": scene_dataset_config,
            "additional_obj_config_paths": [],
            "start_position": position,
            "start_rotation": rotation,
            "info": {"geodesic_distance": ep.geodesic_distance, "euclidean_distance": ep.euclidean_distance,
                     "closest_goal_object_id": _closest_goal(ep, goals, navgrid, cache)},
            "goals": [],
            "start_room": None,
            "shortest_paths": None,
            "object_category": category,
        })
        extra.append({"episode_id": ep.episode_id, "task": ep.task, "seed": int(ep.seed)})
    return {
        "episodes": out,
        "goals_by_category": goals_by_category,
        **category_maps(),
        "compassnav": {"version": FORMAT_VERSION, "scene_id": compassnav_scene_id, "episodes": extra},
    }


def split_document() -> dict:
    """``<split>/<split>.json.gz``: habitat reads the category maps here, episodes per scene."""
    return {"episodes": [], **category_maps()}


def write_json_gz(path: Path, doc: dict) -> int:
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(doc, f)
    return path.stat().st_size


def content_name(habitat_scene_id: str) -> str:
    """A content file's name: the scene file's name without extensions."""
    return PurePosixPath(habitat_scene_id).name.split(".")[0]
