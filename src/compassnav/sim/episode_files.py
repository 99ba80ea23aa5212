"""Episode sets in habitat-lab's ObjectNav ``json.gz`` layout (``ObjectNav-v1``, HM3D v2 names); IIN files read.

One writer (:func:`episodes_document`) for every file compassnav writes: ``save_episodes``
here and the scene exporter's content files (:mod:`compassnav.sim.habitat_export.episodes`).
habitat-lab (``habitat/datasets/object_nav/object_nav_dataset.py``, ``from_json``) builds
each episode with ``ObjectGoalNavEpisode(**episode)``, each goal with ``ObjectGoal(**goal)``
and each view point with ``ObjectViewLocation(**view_point)``: attrs classes
(``habitat/tasks/nav/object_nav_task.py``, ``habitat/tasks/nav/nav.py``,
``habitat/core/dataset.py``), so a key they do not declare is a TypeError and ``iou``, which
``ObjectViewLocation`` requires, must be present (null: compassnav's view points are where
the object is seen, not measured by overlap; habitat-lab types it ``Optional[float]``). So
episodes, goals and view points carry exactly habitat-lab's keys, and what habitat lacks
(task, goal instance ids, goal image pose, seed) sits in one top-level ``"compassnav"``
entry, ``{"version", "episodes": [one object per episode, in file order]}``, which
``from_json`` never reads. Files written before (version 1) held it under a ``"compassnav"``
key in each episode, which habitat-lab rejects; :func:`load_episodes` reads both, and plain
habitat files without either.

Episodes resolve their ``goals`` through ``goals_by_category["<scene basename>_<category>"]``
(``ObjectGoalNavEpisode.goals_key``), and positions are y-up (:mod:`compassnav.sim.frames`).
habitat-lab reads every goal of that entry as the episode's goal set (all instances of the
category: ObjectNav) and renumbers episode ids by position; compassnav's reader takes the
episode's own instances (an IIN episode's one) and ids from the compassnav entry.

habitat-lab's Instance-Image-Goal files (``InstanceImageNav-v1``: a top-level ``goals``
mapping keyed ``<scene stem>_<object id>``, each goal with the camera poses of its goal
images) load too: :func:`load_episodes` hands them to :mod:`compassnav.sim.iin_episode_files`,
which gives IIN episodes (the one instance, the goal image pose from
``image_goals[goal_image_id]``). compassnav writes only the ObjectNav layout.

Category names are mapped in one place, :mod:`compassnav.sim.episode_file_common` (with
the error and the file reader both layouts share; re-exported here): files carry habitat's names (``plant``),
compassnav uses its own (``potted_plant``, see :data:`HABITAT_CATEGORY_NAMES`). Loading also
accepts our names, as older compassnav files wrote them, and rejects any other category.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from compassnav.sim.config import SimConfig
from compassnav.sim.episode_file_common import (
    HABITAT_CATEGORY_NAMES,
    EpisodeFileError,
    episode_error,
    from_habitat_category,
    optional_mapping,
    read_document,
    to_habitat_category,
)
from compassnav.sim.episodes import CATEGORY_TO_TASK_ID, TASKS, facing_yaw
from compassnav.sim.frames import (
    from_habitat_position,
    pose_from_habitat,
    pose_to_habitat,
    to_habitat_position,
    yaw_to_habitat_rotation,
)
from compassnav.sim.iin_episode_files import instance_image_nav_episodes, is_instance_image_nav
from compassnav.sim.types import Episode, SceneObject

FORMAT_VERSION = 2
"""Version of the top-level ``"compassnav"`` entry (1: the entry sat in each episode)."""
EXTENSION_KEY = "compassnav"
"""Top-level key holding what habitat's layout lacks (habitat-lab's ``from_json`` never reads it)."""
DEFAULT_SCENE_DATASET_CONFIG = "default"
"""habitat-lab's default ``Episode.scene_dataset_config`` (``habitat/core/dataset.py``)."""


def goals_key(scene_id: str, category: str) -> str:
    """habitat-lab's ``goals_by_category`` key, ``ObjectGoalNavEpisode.goals_key``:
    ``<basename of the scene id>_<category>`` (category as the file names it)."""
    return f"{PurePosixPath(scene_id).name}_{category}"


def category_maps() -> dict[str, dict[str, int]]:
    """habitat's ``category_to_task_category_id`` and ``category_to_scene_annotation_category_id``
    (habitat's names; the HM3D v2 ids)."""
    ids = {to_habitat_category(c): i for c, i in CATEGORY_TO_TASK_ID.items()}
    return {"category_to_task_category_id": ids, "category_to_scene_annotation_category_id": dict(ids)}


def goal_entry(obj: SceneObject, room_id: str | None = None) -> dict:
    """One ``ObjectGoal`` (exactly its fields): the object's centre, its view points facing
    it, each an ``ObjectViewLocation`` (``agent_state`` + ``iou``, null)."""
    category = to_habitat_category(obj.category)
    vps = np.asarray(obj.view_points, dtype=np.float64).reshape(-1, 2)
    return {
        "position": to_habitat_position(obj.position, float(obj.center[2])),
        "radius": None,
        "object_id": int(obj.id),
        "object_name": f"{category}_{int(obj.id)}",
        "object_name_id": None,
        "object_category": category,
        "room_id": room_id,
        "room_name": obj.room,
        "view_points": [
            {"agent_state": {"position": to_habitat_position(vp),
                             "rotation": yaw_to_habitat_rotation(facing_yaw(vp, obj.position))},
             "iou": None}
            for vp in vps
        ],
    }


def episode_entry(ep: Episode, scene_id: str, scene_dataset_config: str = DEFAULT_SCENE_DATASET_CONFIG,
                  info: dict[str, Any] | None = None) -> dict:
    """One ``ObjectGoalNavEpisode`` (exactly its init fields; ``goals`` empty, habitat-lab
    fills them from ``goals_by_category``); ``info`` adds to the start distances."""
    position, rotation = pose_to_habitat(ep.start)
    return {
        "episode_id": ep.episode_id,
        "scene_id": scene_id,
        "scene_dataset_config": scene_dataset_config,
        "additional_obj_config_paths": [],
        "start_position": position,
        "start_rotation": rotation,
        "info": {"geodesic_distance": ep.geodesic_distance, "euclidean_distance": ep.euclidean_distance,
                 **(info or {})},
        "goals": [],
        "start_room": None,
        "shortest_paths": None,
        "object_category": to_habitat_category(ep.goal_category),
    }


def extension_entry(ep: Episode) -> dict:
    """What habitat's layout lacks, for one episode (an item of the compassnav entry)."""
    image = ep.goal_image_pose
    return {
        "episode_id": ep.episode_id,
        "task": ep.task,
        "goal_object_ids": [int(i) for i in ep.goal_object_ids],
        "goal_image_pose": None if image is None else dict(zip(("position", "rotation"), pose_to_habitat(image),
                                                               strict=True)),
        "seed": int(ep.seed),
    }


def episodes_document(
    episodes: Sequence[Episode],
    goals: Callable[[Episode], list[dict]],
    scene_id: Callable[[Episode], str] | None = None,
    scene_dataset_config: str = DEFAULT_SCENE_DATASET_CONFIG,
    info: Callable[[Episode], dict[str, Any]] | None = None,
    same_goals: bool = False,
    extension: dict[str, Any] | None = None,
) -> dict:
    """The one writer of habitat-lab ObjectNav documents: ``episodes`` with their goals in
    ``goals_by_category`` and the category maps; the project's extras under
    :data:`EXTENSION_KEY` (``extension`` adds file-level ones).

    ``goals(ep)`` gives the :func:`goal_entry` list of ``ep``'s ``goals_by_category`` entry
    (asked once per entry); each episode's goal instances must be among it, all of it with
    ``same_goals`` (habitat-lab reads the whole entry as the goal set). ``scene_id(ep)`` is
    the file's scene id (default the episode's), ``info(ep)`` more ``info`` keys."""
    by_basename: dict[str, str] = {}
    for sid in sorted({scene_id(ep) if scene_id else ep.scene_id for ep in episodes}):
        other = by_basename.setdefault(PurePosixPath(sid).name, sid)
        if other != sid:  # habitat keys goals by the scene's basename: they would collide
            raise ValueError(f"scenes {other!r} and {sid!r} share a basename; write them to separate files")
    goals_by_category: dict[str, list[dict]] = {}
    out = []
    for ep in episodes:
        sid = scene_id(ep) if scene_id else ep.scene_id
        category = to_habitat_category(ep.goal_category)
        key = goals_key(sid, category)
        if key not in goals_by_category:
            goals_by_category[key] = goals(ep)
        known = {g["object_id"] for g in goals_by_category[key]}
        wanted = {int(i) for i in ep.goal_object_ids}
        if missing := sorted(wanted - known):
            raise ValueError(f"episode {ep.episode_id!r}: goal objects {missing} not among the "
                             f"{ep.goal_category!r} objects of scene {ep.scene_id!r}")
        if same_goals and wanted != known:
            raise ValueError(f"episode {ep.episode_id!r}: its goals differ from the other {category!r} episodes'")
        out.append(episode_entry(ep, sid, scene_dataset_config, info(ep) if info else None))
    return {
        "episodes": out,
        "goals_by_category": goals_by_category,
        **category_maps(),
        EXTENSION_KEY: {"version": FORMAT_VERSION, **(extension or {}),
                        "episodes": [extension_entry(ep) for ep in episodes]},
    }


def write_json_gz(path: str | Path, doc: dict) -> int:
    """Write ``doc`` as gzip-compressed JSON (parents made); returns the file's size."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(doc, f)
    return path.stat().st_size


def save_episodes(
    path: str | Path, episodes: list[Episode], objects_by_scene: dict[str, list[SceneObject]]
) -> Path:
    """Write ``episodes`` as habitat-lab ObjectNav json.gz (:func:`episodes_document`); each
    episode's goals are every object of its category in ``objects_by_scene[scene]``."""
    path = Path(path)
    for ep in episodes:
        if ep.scene_id not in objects_by_scene:
            raise ValueError(f"episode {ep.episode_id!r}: no objects given for scene {ep.scene_id!r}")

    def goals(ep: Episode) -> list[dict]:
        return [goal_entry(o) for o in objects_by_scene[ep.scene_id] if o.category == ep.goal_category]

    write_json_gz(path, episodes_document(episodes, goals))
    return path


def load_episodes(path: str | Path) -> list[Episode]:
    """Read a habitat episode json.gz: ObjectNav, ours (the compassnav entry at the top, or,
    version 1, in each episode) or habitat's own without one (every goal of the entry); or
    habitat-lab's InstanceImageNav-v1 (top-level ``goals``, :mod:`compassnav.sim.iin_episode_files`)."""
    path = Path(path)
    doc = read_document(path)
    if is_instance_image_nav(path, doc):
        return instance_image_nav_episodes(path, doc)
    goals = doc.get("goals_by_category", {})
    if not isinstance(goals, dict):
        raise EpisodeFileError(f"episode file {str(path)!r}: 'goals_by_category' is not a mapping")
    extras = _extensions(path, doc)
    episodes = []
    for n, raw in enumerate(doc["episodes"]):
        try:
            episodes.append(_parse_episode(raw, goals, extras[n] if extras is not None else None))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise episode_error(path, n, raw, exc) from exc
    return episodes


def _extensions(path: Path, doc: dict) -> list[dict] | None:
    """The top-level compassnav entry's per-episode objects (file order), None without one."""
    try:
        top = optional_mapping(doc, EXTENSION_KEY)
        items = top.get("episodes")
        if items is None:
            return None
        if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
            raise ValueError(f"'{EXTENSION_KEY}.episodes' must be a list of JSON objects")
        if len(items) != len(doc["episodes"]):
            raise ValueError(f"'{EXTENSION_KEY}.episodes' has {len(items)} entries for {len(doc['episodes'])} episodes")
    except ValueError as exc:
        raise EpisodeFileError(f"episode file {str(path)!r}: {exc}") from exc
    return items


def _parse_episode(raw: dict, goals_by_category: dict, extra: dict | None = None) -> Episode:
    scene_id, file_category = str(raw["scene_id"]), str(raw["object_category"])
    category = from_habitat_category(file_category)
    key = goals_key(scene_id, file_category)
    if key not in goals_by_category:
        raise ValueError(f"no goals_by_category entry {key!r}")
    goal_list = goals_by_category[key]
    ext = optional_mapping(raw, EXTENSION_KEY)  # version 1: the extras inside the episode
    if extra is not None:
        if EXTENSION_KEY in raw:
            raise ValueError(f"extras both in the episode and in the top-level {EXTENSION_KEY!r} entry")
        if "episode_id" in extra and str(extra["episode_id"]) != str(raw["episode_id"]):
            raise ValueError(f"the top-level {EXTENSION_KEY!r} entry at its position is episode "
                             f"{extra['episode_id']!r}: the lists are out of order")
        ext = extra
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
    info = optional_mapping(raw, "info")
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
    "EXTENSION_KEY",
    "FORMAT_VERSION",
    "HABITAT_CATEGORY_NAMES",
    "EpisodeFileError",
    "category_maps",
    "episode_entry",
    "episode_error",
    "episodes_document",
    "extension_entry",
    "from_habitat_category",
    "goal_entry",
    "goals_key",
    "load_episodes",
    "optional_mapping",
    "read_document",
    "save_episodes",
    "to_habitat_category",
    "write_json_gz",
]


def episodes_for_backend(episodes: list[Episode], sim: SimConfig) -> list[Episode]:
    """``episodes`` with their scenes named as ``sim``'s backend names them: the procedural
    houses keep the file's ids; the glb backend maps habitat's GLB paths to
    ``glb/<split>/<folder>`` of ``sim.scene_dir`` (:func:`~compassnav.sim.glb.simulator.glb_scene_for`)."""
    if sim.backend != "glb":
        return episodes
    from compassnav.sim.glb.simulator import glb_scene_for  # noqa: PLC0415  (reads nothing until asked)

    named: dict[str, str] = {}
    out = []
    for ep in episodes:
        if ep.scene_id not in named:
            named[ep.scene_id] = glb_scene_for(ep.scene_id, sim.scene_dir or "")
        out.append(dataclasses.replace(ep, scene_id=named[ep.scene_id]))
    return out


def file_episode(sim: object, sim_config: SimConfig, path: str | Path, episode: str) -> Episode:
    """``--episode`` of a command given ``--episodes-file``: the file's episode at that index
    (file order, as ``eval run`` numbers them; digits are always an index, habitat's ids
    being digits too) or with that ``episode_id``, named for
    ``sim``'s backend and adopted by it. Raises :class:`EpisodeFileError` naming the file."""
    episodes = episodes_for_backend(load_episodes(path), sim_config)
    text = str(episode).strip()
    if text.isdigit():
        if int(text) >= len(episodes):
            raise EpisodeFileError(f"episode file {str(path)!r} holds {len(episodes)} episodes; index {text} asked for")
        return adopt_episode(sim, episodes[int(text)])
    found = [ep for ep in episodes if ep.episode_id == text]
    if not found:
        raise EpisodeFileError(f"episode file {str(path)!r} has no episode {text!r}")
    return adopt_episode(sim, found[0])


def adopt_episode(sim: object, episode: Episode) -> Episode:
    """``episode`` as ``sim`` can run it: a backend whose floor is derived from a mesh may
    move a file's start onto it (the glb backend's ``adopt_episode``); others run it as it is."""
    adopt = getattr(sim, "adopt_episode", None)
    return episode if adopt is None else adopt(episode)
