"""An exported scene's ObjectNav episodes in habitat-lab's ``ObjectNav-v1`` layout.

habitat-lab (``habitat/datasets/object_nav/object_nav_dataset.py``) reads a split as
``<split>/<split>.json.gz`` (category maps, no episodes) plus one
``<split>/content/<scene>.json.gz`` per scene. A content file is written by the project's
one writer of such files, :func:`compassnav.sim.episode_files.episodes_document` (which says
why episodes, goals and view points carry exactly habitat-lab's keys and the project's
extras sit in a top-level ``"compassnav"`` entry); here it gets the scene's habitat id (the
path under habitat's ``scenes_dir``), its dataset config, each goal's region as
``room_id`` and the nearest goal instance as ``info.closest_goal_object_id``, and the
entry also records the project's scene id. Positions and rotations are habitat's y-up ones
(:mod:`compassnav.sim.frames`), heights from the floor (0). compassnav's own reader
(:func:`compassnav.sim.episode_files.load_episodes`) loads a content file as it is.
"""

from __future__ import annotations

from pathlib import PurePosixPath

import numpy as np

from compassnav.sim.episode_files import (
    category_maps,
    episodes_document,
    goal_entry,
    write_json_gz,
)
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Episode, SceneObject

__all__ = ["category_maps", "content_document", "content_name", "goal_entry", "split_document", "write_json_gz"]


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
    cache = DistanceFieldCache()

    def instances(ep: Episode) -> list[SceneObject]:
        ids = {int(i) for i in ep.goal_object_ids}
        goals = [o for o in objects if int(o.id) in ids]
        if not goals:
            raise ValueError(f"episode {ep.episode_id!r}: none of its goal objects {list(ep.goal_object_ids)} in the scene")
        return goals

    def goals(ep: Episode) -> list[dict]:
        return [goal_entry(o, None if regions.get(int(o.id), -1) < 0 else str(regions[int(o.id)]))
                for o in instances(ep)]

    return episodes_document(
        episodes, goals, scene_id=lambda ep: habitat_scene_id, scene_dataset_config=scene_dataset_config,
        info=lambda ep: {"closest_goal_object_id": _closest_goal(ep, instances(ep), navgrid, cache)},
        same_goals=True, extension={"scene_id": compassnav_scene_id})


def split_document() -> dict:
    """``<split>/<split>.json.gz``: habitat reads the category maps here, episodes per scene."""
    return {"episodes": [], **category_maps()}


def content_name(habitat_scene_id: str) -> str:
    """A content file's name: the scene file's name without extensions."""
    return PurePosixPath(habitat_scene_id).name.split(".")[0]
