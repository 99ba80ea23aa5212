"""habitat-lab's Instance-Image-Goal episode files (``InstanceImageNav-v1``) as compassnav episodes.

HM3D's ``instance_imagenav_hm3d_v3`` and its siblings are read by habitat-lab's
``InstanceImageNavDatasetV1.from_json``
(``habitat-lab/habitat/datasets/image_nav/instance_image_nav_dataset.py``), with the attrs
classes of ``habitat-lab/habitat/tasks/nav/instance_image_nav_task.py``. Unlike ObjectNav's
``goals_by_category`` (every instance of a category), a file holds one goal per instance:

* top level: ``{"episodes": [...], "goals": {"<scene>_<object id>": InstanceImageGoal}}``;
* an episode (``InstanceImageGoalNavEpisode``): ObjectNav's episode fields
  (``episode_id``, ``scene_id``, ``start_position``, ``start_rotation``, ``info`` with
  ``geodesic_distance``, ...) plus ``goal_object_id``, ``goal_image_id`` and an optional
  ``object_category``; its goal is ``goals[goal_key]``, ``goal_key`` being the scene id's
  basename without ``.glb`` then ``.basis``, ``_``, the goal object id
  (``TEEsavR23oF.basis.glb``, 12 -> ``TEEsavR23oF_12``);
* a goal (``InstanceImageGoal``, an ``ObjectGoal``): ``object_id``, ``object_name``,
  ``object_category``, ``position``, ``view_points`` (``agent_state`` + ``iou``) and
  ``image_goals``, a list of ``InstanceImageParameters`` (``position``, ``rotation``,
  ``hfov``, ``image_dimensions``, ``frame_coverage``, ``object_coverage``);
* the goal image is rendered from ``image_goals[goal_image_id]``: a camera pose in the
  world (``InstanceImageGoalSensor`` sets it as the sensor's state as it is).

An episode becomes a compassnav ``Episode`` with task ``"iin"``: the one goal instance, its
view points, the start, and the goal image pose from that camera pose, all converted from
habitat's y-up frame (:mod:`compassnav.sim.frames`; a tilted camera keeps its heading on the
ground, its height is dropped), the category through
:data:`~compassnav.sim.episode_files.HABITAT_CATEGORY_NAMES`. The camera's ``hfov`` and
``image_dimensions`` are not used: compassnav renders every goal image with its own camera
(``sim.episodes.goal_image_hfov_deg``), so the agent sees goal images as it was trained to.
"""

from __future__ import annotations

import math
from pathlib import Path, PurePosixPath

import numpy as np

from compassnav.sim.episode_file_common import (
    EpisodeFileError,
    episode_error,
    from_habitat_category,
    optional_mapping,
)
from compassnav.sim.frames import from_habitat_position, pose_from_habitat
from compassnav.sim.types import Episode

INSTANCE_GOALS_KEY = "goals"
"""Top-level key of an InstanceImageNav file's goals (ObjectNav files have ``goals_by_category``)."""
GOAL_KEY_SUFFIXES = (".glb", ".basis")
"""Stripped from the scene's basename, in this order, by ``InstanceImageGoalNavEpisode.goal_key``."""
TASK = "iin"


def is_instance_image_nav(path: Path, doc: dict) -> bool:
    """Whether ``doc`` is in the InstanceImageNav layout (a top-level ``goals`` mapping); a
    file with ObjectNav's ``goals_by_category`` as well is refused: which goals would count?"""
    if INSTANCE_GOALS_KEY not in doc:
        return False
    if "goals_by_category" in doc:
        raise EpisodeFileError(f"episode file {str(path)!r} has both 'goals' (InstanceImageNav) and "
                               "'goals_by_category' (ObjectNav); expected one")
    if not isinstance(doc[INSTANCE_GOALS_KEY], dict):
        raise EpisodeFileError(f"episode file {str(path)!r}: '{INSTANCE_GOALS_KEY}' is not a mapping")
    return True


def instance_goal_key(scene_id: str, goal_object_id: object) -> str:
    """habitat-lab's ``InstanceImageGoalNavEpisode.goal_key``: ``<scene stem>_<goal object id>``."""
    stem = PurePosixPath(scene_id).name
    for suffix in GOAL_KEY_SUFFIXES:
        stem = stem.removesuffix(suffix)
    return f"{stem}_{goal_object_id}"


def instance_image_nav_episodes(path: Path, doc: dict) -> list[Episode]:
    """The episodes of an InstanceImageNav document read from ``path`` (named in errors)."""
    goals = doc[INSTANCE_GOALS_KEY]
    episodes = []
    for n, raw in enumerate(doc["episodes"]):
        try:
            episodes.append(_parse_episode(raw, goals))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise episode_error(path, n, raw, exc) from exc
    return episodes


def _given(raw: dict, key: str) -> object:
    """``raw[key]``, which habitat-lab's ``not_none_validator`` requires to be present and not null."""
    value = raw[key]
    if value is None:
        raise ValueError(f"{key!r} is null")
    return value


def _object(value: object, what: str) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{what} must be a JSON object, got {type(value).__name__}")
    return value


def _parse_episode(raw: object, goals: dict) -> Episode:
    raw = _object(raw, "the episode")
    scene_id, object_id = str(_given(raw, "scene_id")), _given(raw, "goal_object_id")
    image_id = _given(raw, "goal_image_id")
    if isinstance(image_id, bool) or not isinstance(image_id, int):
        raise ValueError(f"goal_image_id must be an integer, got {image_id!r}")
    key = instance_goal_key(scene_id, object_id)
    if key not in goals:
        raise ValueError(f"no '{INSTANCE_GOALS_KEY}' entry {key!r} (scene stem _ goal_object_id)")
    goal = _object(goals[key], f"goals[{key!r}]")
    if str(_given(goal, "object_id")) != str(object_id):
        raise ValueError(f"goals[{key!r}] is object {goal['object_id']!r}, not goal_object_id {object_id!r}")
    images = _given(goal, "image_goals")
    if not isinstance(images, list) or not 0 <= image_id < len(images):
        count = len(images) if isinstance(images, list) else "no list of"
        raise ValueError(f"goal_image_id {image_id} is out of range: goals[{key!r}] has {count} image_goals")
    image = _object(images[image_id], f"goals[{key!r}].image_goals[{image_id}]")
    view_points = [from_habitat_position(_object(vp, "a view point")["agent_state"]["position"])[0]
                   for vp in goal.get("view_points") or []]
    if not view_points:  # success is measured against them
        raise ValueError(f"goals[{key!r}] has no view_points")
    start = pose_from_habitat(_given(raw, "start_position"), _given(raw, "start_rotation"))
    info = optional_mapping(raw, "info")
    return Episode(
        episode_id=str(_given(raw, "episode_id")),
        scene_id=scene_id,
        task=TASK,
        start=start,
        goal_category=from_habitat_category(str(raw.get("object_category") or goal["object_category"])),
        goal_object_ids=(int(goal["object_id"]),),
        goal_view_points=np.array(view_points, dtype=np.float64).reshape(-1, 2),
        geodesic_distance=float(info.get("geodesic_distance", math.nan)),
        euclidean_distance=float(info.get("euclidean_distance", math.nan)),
        goal_image_pose=pose_from_habitat(_given(image, "position"), _given(image, "rotation")),
    )


__all__ = ["GOAL_KEY_SUFFIXES", "INSTANCE_GOALS_KEY", "instance_goal_key", "instance_image_nav_episodes",
           "is_instance_image_nav"]
