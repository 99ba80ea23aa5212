"""Episode sets in habitat's ObjectNav ``json.gz`` layout (``objectnav_hm3d_v2``).

Episodes resolve their ``goals`` through ``goals_by_category["<scene>_<category>"]``, and
positions are y-up (:mod:`compassnav.sim.frames`). What habitat lacks (task, goal instance
ids, goal image pose, seed) goes under a ``"compassnav"`` key per episode, which habitat-lab
ignores; plain habitat files without it load too.

Category names are mapped here and only here: files carry habitat's names (``plant``),
compassnav uses its own (``potted_plant``, see :data:`HABITAT_CATEGORY_NAMES`). Loading also
accepts our names, as older compassnav files wrote them, and rejects any other category.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path, PurePosixPath

import numpy as np

from compassnav.sim.episodes import CATEGORY_TO_TASK_ID, TASKS, facing_yaw
from compassnav.sim.frames import (
    from_habitat_position,
    pose_from_habitat,
    pose_to_habitat,
    to_habitat_position,
    yaw_to_habitat_rotation,
)
from compassnav.sim.types import GOAL_CATEGORIES, Episode, SceneObject

FORMAT_VERSION = 1
EXTENSION_KEY = "compassnav"
"""Per-episode key holding what habitat's layout lacks (habitat-lab ignores unknown keys)."""


class EpisodeFileError(ValueError):
    """An episode file is missing, unreadable or not in the expected layout."""


HABITAT_CATEGORY_NAMES: dict[str, str] = {"potted_plant": "plant"}
"""Our goal category -> its name in habitat's ObjectNav HM3D v2 files, where they differ
(habitat: chair, bed, plant, toilet, tv_monitor, sofa). Files carry habitat's names; the
rest of compassnav uses ours."""

_FROM_HABITAT: dict[str, str] = {v: k for k, v in HABITAT_CATEGORY_NAMES.items()}


def to_habitat_category(category: str) -> str:
    """The name habitat's files use for our goal category ``category``."""
    return HABITAT_CATEGORY_NAMES.get(category, category)


def from_habitat_category(name: str) -> str:
    """Our goal category for a file's category ``name`` (habitat's, or ours as older
    compassnav files wrote it); ValueError if it is no goal category."""
    category = _FROM_HABITAT.get(name, name)
    if category not in GOAL_CATEGORIES:
        expected = sorted({to_habitat_category(c) for c in GOAL_CATEGORIES})
        raise ValueError(f"unknown object category {name!r}; expected one of {expected}")
    return category


def goals_key(scene_id: str, category: str) -> str:
    """habitat-lab's ``goals_by_category`` key, ``ObjectGoalNavEpisode.goals_key``:
    ``<basename of the scene id>_<category>`` (category as the file names it)."""
    return f"{PurePosixPath(scene_id).name}_{category}"


def _goal_entry(scene_id: str, obj: SceneObject) -> dict:
    vps = np.asarray(obj.view_points, dtype=np.float64).reshape(-1, 2)
    category = to_habitat_category(obj.category)
    return {
        "object_id": int(obj.id),
        "object_name": f"{category}_{int(obj.id)}",
        "object_category": category,
        "room_name": obj.room,
        "position": to_habitat_position(obj.position, float(obj.center[2])),
        "view_points": [
            {
                "agent_state": {
                    "position": to_habitat_position(vp),
                    "rotation": yaw_to_habitat_rotation(facing_yaw(vp, obj.position)),
                }
            }
            for vp in vps
        ],
    }


def save_episodes(
    path: str | Path, episodes: list[Episode], objects_by_scene: dict[str, list[SceneObject]]
) -> Path:
    """Write ``episodes`` as habitat ObjectNav json.gz; goals come from ``objects_by_scene``."""
    path = Path(path)
    goals_by_category: dict[str, list[dict]] = {}
    out = []
    by_basename: dict[str, str] = {}
    for sid in sorted({ep.scene_id for ep in episodes}):
        other = by_basename.setdefault(PurePosixPath(sid).name, sid)
        if other != sid:  # habitat keys goals by the scene's basename: they would collide
            raise ValueError(f"scenes {other!r} and {sid!r} share a basename; write them to separate files")
    for ep in episodes:
        if ep.scene_id not in objects_by_scene:
            raise ValueError(
                f"episode {ep.episode_id!r}: no objects given for scene {ep.scene_id!r}"
            )
        file_category = to_habitat_category(ep.goal_category)
        key = goals_key(ep.scene_id, file_category)
        if key not in goals_by_category:
            goals_by_category[key] = [
                _goal_entry(ep.scene_id, o)
                for o in objects_by_scene[ep.scene_id]
                if o.category == ep.goal_category
            ]
        known = {g["object_id"] for g in goals_by_category[key]}
        missing = [i for i in ep.goal_object_ids if i not in known]
        if missing:
            raise ValueError(
                f"episode {ep.episode_id!r}: goal objects {missing} not among the "
                f"{ep.goal_category!r} objects of scene {ep.scene_id!r}"
            )
        position, rotation = pose_to_habitat(ep.start)
        out.append(
            {
                "episode_id": ep.episode_id,
                "scene_id": ep.scene_id,
                "start_position": position,
                "start_rotation": rotation,
                "object_category": file_category,
                "info": {
                    "geodesic_distance": ep.geodesic_distance,
                    "euclidean_distance": ep.euclidean_distance,
                },
                "goals": [],
                "start_room": None,
                "shortest_paths": None,
                EXTENSION_KEY: {
                    "version": FORMAT_VERSION,
                    "task": ep.task,
                    "goal_object_ids": [int(i) for i in ep.goal_object_ids],
                    "goal_image_pose": None
                    if ep.goal_image_pose is None
                    else dict(
                        zip(
                            ("position", "rotation"),
                            pose_to_habitat(ep.goal_image_pose),
                            strict=True,
                        )
                    ),
                    "seed": int(ep.seed),
                },
            }
        )
    task_ids = {to_habitat_category(c): i for c, i in CATEGORY_TO_TASK_ID.items()}
    doc = {
        "episodes": out,
        "goals_by_category": goals_by_category,
        "category_to_task_category_id": task_ids,
        "category_to_scene_annotation_category_id": dict(task_ids),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(doc, f)
    return path


def load_episodes(path: str | Path) -> list[Episode]:
    """Read a habitat ObjectNav json.gz (ours, or habitat's own without the compassnav key)."""
    path = Path(path)
    if not path.is_file():
        raise EpisodeFileError(f"episode file {str(path)!r} does not exist")
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise EpisodeFileError(
            f"episode file {str(path)!r} is not gzip-compressed JSON: {exc}"
        ) from exc
    except json.JSONDecodeError as exc:
        raise EpisodeFileError(f"episode file {str(path)!r} is not valid JSON: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise EpisodeFileError(f"episode file {str(path)!r} has no 'episodes' list")
    goals = doc.get("goals_by_category", {})
    if not isinstance(goals, dict):
        raise EpisodeFileError(f"episode file {str(path)!r}: 'goals_by_category' is not a mapping")
    episodes = []
    for n, raw in enumerate(doc["episodes"]):
        try:
            episodes.append(_parse_episode(raw, goals))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            what = exc.args[0] if isinstance(exc, KeyError) else exc
            label = raw.get("episode_id", n) if isinstance(raw, dict) else n
            raise EpisodeFileError(
                f"episode file {str(path)!r}, episode {label!r}: "
                f"{'missing key ' + repr(what) if isinstance(exc, KeyError) else what}"
            ) from exc
    return episodes


def _optional_mapping(raw: dict, key: str) -> dict:
    """``raw[key]`` when it is an object, ``{}`` when absent or null; anything else is an error."""
    value = raw.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{key!r} must be a JSON object, got {type(value).__name__}")
    return value


def _parse_episode(raw: dict, goals_by_category: dict) -> Episode:
    scene_id, file_category = str(raw["scene_id"]), str(raw["object_category"])
    category = from_habitat_category(file_category)
    key = goals_key(scene_id, file_category)
    if key not in goals_by_category:
        raise ValueError(f"no goals_by_category entry {key!r}")
    goal_list = goals_by_category[key]
    ext = _optional_mapping(raw, EXTENSION_KEY)
    task = ext.get("task", "objectnav")
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {list(TASKS)}")
    by_id = {int(g["object_id"]): g for g in goal_list}
    ids = [int(i) for i in ext.get("goal_object_ids", list(by_id))]
    for i in ids:
        if i not in by_id:
            raise ValueError(f"goal object {i} not in goals_by_category[{key!r}]")
    vps = [
        from_habitat_position(vp["agent_state"]["position"])[0]
        for i in ids
        for vp in by_id[i]["view_points"]
    ]
    image = ext.get("goal_image_pose")
    info = _optional_mapping(raw, "info")
    start = pose_from_habitat(raw["start_position"], raw["start_rotation"])
    return Episode(
        episode_id=str(raw["episode_id"]),
        scene_id=scene_id,
        task=task,
        start=start,
        goal_category=category,
        goal_object_ids=tuple(ids),
        goal_view_points=np.array(vps, dtype=np.float64).reshape(-1, 2),
        geodesic_distance=float(info.get("geodesic_distance", math.nan)),
        euclidean_distance=float(info.get("euclidean_distance", math.nan)),
        goal_image_pose=None
        if image is None
        else pose_from_habitat(image["position"], image["rotation"]),
        seed=int(ext.get("seed", 0)),
    )


__all__ = [
    "HABITAT_CATEGORY_NAMES",
    "EpisodeFileError",
    "from_habitat_category",
    "goals_key",
    "load_episodes",
    "save_episodes",
    "to_habitat_category",
]
