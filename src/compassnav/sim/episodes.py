"""ObjectNav and Instance-Image-Goal episodes: sampling, and habitat's json.gz interchange.

Sampling follows habitat-lab's ObjectNav dataset generation: a navigable start with a random
heading, a goal category present in the scene, and a start-to-goal geodesic distance (to the
nearest view point of any instance) inside ``[min_geodesic_m, max_geodesic_m]`` (habitat's
generator uses 1-30 m). Geodesic distance comes from :mod:`compassnav.sim.geodesic`, one field
per goal set. Instance-Image-Goal (Krantz et al., habitat's InstanceImageNav) fixes one
instance and adds the pose its goal image is rendered from: a view point facing the object.

Files use habitat's ObjectNav layout (``objectnav_hm3d_v2`` ``*.json.gz``): episodes whose
``goals`` are resolved through ``goals_by_category["<scene>_<category>"]``, positions y-up
(:mod:`compassnav.sim.frames`). What habitat lacks (task, goal instance ids, goal image pose,
seed) goes under a ``"compassnav"`` key per episode, which habitat-lab ignores.
"""

from __future__ import annotations

import gzip
import json
import math
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from compassnav.sim.config import EpisodeConfig
from compassnav.sim.frames import (
    from_habitat_position,
    pose_from_habitat,
    pose_to_habitat,
    to_habitat_position,
    yaw_to_habitat_rotation,
)
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Episode, Pose, SceneObject, wrap_angle

GOAL_CATEGORIES: tuple[str, ...] = ("chair", "bed", "toilet", "sofa", "potted_plant", "tv_monitor")
"""The paper's six ObjectNav goal categories (HM3D ObjectNav; habitat names plant "plant")."""

CATEGORY_TO_TASK_ID: dict[str, int] = {
    # habitat-lab objectnav_hm3d_v2 ids (chair 0, bed 1, plant 2, toilet 3, tv_monitor 4, sofa 5)
    "chair": 0,
    "bed": 1,
    "potted_plant": 2,
    "toilet": 3,
    "tv_monitor": 4,
    "sofa": 5,
}

TASKS = ("objectnav", "iin")

SAMPLE_BATCH = 256
"""Start candidates drawn and looked up at once (one vectorised field lookup per batch)."""

MAX_SAMPLE_BATCHES = 200
"""Batches tried before giving up on a scene whose free space rarely meets the distance band."""

GOAL_IMAGE_MIN_DISTANCE_QUANTILE = 0.5
"""IIN goal images are taken from the farther half of the instance's view points, so the
object fits the frame (view points lie within 1 m; a bed seen from 0.3 m fills the image)."""

FORMAT_VERSION = 1


class EpisodeFileError(ValueError):
    """An episode file is missing, unreadable or not in the expected layout."""


# -- sampling ------------------------------------------------------------------------------


def _check_categories(categories: Sequence[str]) -> list[str]:
    cats = list(categories)
    for c in cats:
        if c not in GOAL_CATEGORIES:
            raise ValueError(
                f"unknown goal category {c!r}; expected one of {list(GOAL_CATEGORIES)}"
            )
    if not cats:
        raise ValueError("no goal categories given")
    return cats


def _rng(scene_id: str, seed: int, task: str) -> np.random.Generator:
    """Independent stream per (seed, scene, task); stable across runs (crc32, not hash())."""
    return np.random.default_rng([int(seed), zlib.crc32(scene_id.encode()), TASKS.index(task)])


def _view_points(objs: list[SceneObject]) -> np.ndarray:
    pts = [np.asarray(o.view_points, dtype=np.float64).reshape(-1, 2) for o in objs]
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def _draw_starts(
    rng: np.random.Generator, free_pts: np.ndarray, cell: float
) -> tuple[np.ndarray, np.ndarray]:
    """A batch of starts uniform over free space (cell centre + jitter inside the cell)."""
    idx = rng.integers(len(free_pts), size=SAMPLE_BATCH)
    jitter = rng.uniform(-0.5, 0.5, size=(SAMPLE_BATCH, 2)) * cell
    yaw = rng.uniform(-math.pi, math.pi, size=SAMPLE_BATCH)
    return free_pts[idx] + jitter, yaw


def _sample(
    task: str,
    scene_id: str,
    navgrid: NavigableGrid,
    goal_sets: list[tuple[str, list[SceneObject]]],
    count: int,
    seed: int,
    config: EpisodeConfig,
    cache: DistanceFieldCache,
) -> list[Episode]:
    if count < 0:
        raise ValueError(f"episode count must be >= 0, got {count}")
    if config.min_geodesic_m > config.max_geodesic_m:
        raise ValueError(
            f"min_geodesic_m {config.min_geodesic_m} > max_geodesic_m {config.max_geodesic_m}"
        )
    rng = _rng(scene_id, seed, task)
    free_pts = navgrid.free_points()
    if len(free_pts) == 0:
        raise ValueError(f"scene {scene_id!r} has no navigable cell")
    fields = [cache.get(navgrid, _view_points(objs)) for _, objs in goal_sets]
    usable = [k for k, f in enumerate(fields) if f.reachable.any()]
    if not usable:
        raise ValueError(f"scene {scene_id!r}: no goal reachable for task {task!r}")
    episodes: list[Episode] = []
    for _ in range(MAX_SAMPLE_BATCHES):
        if len(episodes) >= count:
            break
        starts, yaws = _draw_starts(rng, free_pts, navgrid.cell_size)
        goals = rng.choice(usable, size=SAMPLE_BATCH)
        for k in usable:
            sel = np.nonzero(goals == k)[0]
            if len(sel) == 0:
                continue
            d = fields[k].lookup(starts[sel])
            goals[sel[~((d >= config.min_geodesic_m) & (d <= config.max_geodesic_m))]] = -1
        for i in np.nonzero(goals >= 0)[0]:
            if len(episodes) >= count:
                break
            episodes.append(
                _make_episode(
                    task,
                    scene_id,
                    goal_sets[goals[i]],
                    fields[goals[i]],
                    starts[i],
                    yaws[i],
                    len(episodes),
                    seed,
                    rng,
                )
            )
    if len(episodes) < count:
        raise ValueError(
            f"scene {scene_id!r}: found only {len(episodes)} of {count} {task} episodes with geodesic "
            f"distance in [{config.min_geodesic_m}, {config.max_geodesic_m}] m"
        )
    return episodes


def _make_episode(task, scene_id, goal_set, field, start, yaw, index, seed, rng) -> Episode:
    category, objs = goal_set
    vps = _view_points(objs)
    pose = Pose(float(start[0]), float(start[1]), wrap_angle(float(yaw)))
    geo = float(field.lookup(start[None])[0])
    euclid = float(np.min(np.hypot(*(vps - start).T)))
    image_pose = _goal_image_pose(objs[0], rng) if task == "iin" else None
    return Episode(
        episode_id=f"{scene_id}:{task}:{seed}:{index:05d}",
        scene_id=scene_id,
        task=task,
        start=pose,
        goal_category=category,
        goal_object_ids=tuple(int(o.id) for o in objs),
        goal_view_points=vps,
        geodesic_distance=geo,
        euclidean_distance=euclid,
        goal_image_pose=image_pose,
        seed=int(seed),
    )


def facing_yaw(point: np.ndarray, target: np.ndarray) -> float:
    """Yaw at ``point`` that looks at ``target`` on the ground plane."""
    d = np.asarray(target, dtype=np.float64)[:2] - np.asarray(point, dtype=np.float64)[:2]
    return wrap_angle(math.atan2(d[1], d[0]))


def _goal_image_pose(obj: SceneObject, rng: np.random.Generator) -> Pose:
    vps = np.asarray(obj.view_points, dtype=np.float64).reshape(-1, 2)
    dist = np.hypot(*(vps - obj.position).T)
    far = np.nonzero(dist >= np.quantile(dist, GOAL_IMAGE_MIN_DISTANCE_QUANTILE))[0]
    vp = vps[far[rng.integers(len(far))]]
    return Pose(float(vp[0]), float(vp[1]), facing_yaw(vp, obj.position))


def _goal_objects(
    objects: list[SceneObject], categories: Sequence[str]
) -> dict[str, list[SceneObject]]:
    cats = _check_categories(categories)
    by_cat: dict[str, list[SceneObject]] = {}
    for o in objects:
        if o.category in cats and len(np.asarray(o.view_points).reshape(-1, 2)):
            by_cat.setdefault(o.category, []).append(o)
    return {c: by_cat[c] for c in cats if c in by_cat}


def sample_objectnav_episodes(
    scene_id: str,
    navgrid: NavigableGrid,
    objects: list[SceneObject],
    count: int,
    seed: int,
    config: EpisodeConfig | None = None,
    categories: Sequence[str] = GOAL_CATEGORIES,
    cache: DistanceFieldCache | None = None,
) -> list[Episode]:
    """``count`` ObjectNav episodes in one scene, deterministic in ``seed``.

    The goal category is drawn uniformly among ``categories`` present (with view points and
    reachable) in the scene; its goal set is every view point of every instance.
    Raises ValueError on an unknown category or when the scene cannot supply the episodes.
    """
    by_cat = _goal_objects(objects, categories)
    if not by_cat:
        raise ValueError(f"scene {scene_id!r} has none of the goal categories {list(categories)}")
    goal_sets = list(by_cat.items())
    return _sample(
        "objectnav",
        scene_id,
        navgrid,
        goal_sets,
        count,
        seed,
        config or EpisodeConfig(),
        cache or DistanceFieldCache(),
    )


def sample_iin_episodes(
    scene_id: str,
    navgrid: NavigableGrid,
    objects: list[SceneObject],
    count: int,
    seed: int,
    config: EpisodeConfig | None = None,
    categories: Sequence[str] = GOAL_CATEGORIES,
    cache: DistanceFieldCache | None = None,
) -> list[Episode]:
    """``count`` Instance-Image-Goal episodes: one goal instance each, drawn uniformly among the
    scene's instances of ``categories``; ``goal_image_pose`` faces the instance from one of its
    view points (the simulator renders the goal image there)."""
    by_cat = _goal_objects(objects, categories)
    goal_sets = [(c, [o]) for c, objs in by_cat.items() for o in objs]
    if not goal_sets:
        raise ValueError(f"scene {scene_id!r} has none of the goal categories {list(categories)}")
    return _sample(
        "iin",
        scene_id,
        navgrid,
        goal_sets,
        count,
        seed,
        config or EpisodeConfig(),
        cache or DistanceFieldCache(),
    )


# -- habitat json.gz -----------------------------------------------------------------------


def goals_key(scene_id: str, category: str) -> str:
    """habitat's ``goals_by_category`` key: ``<scene>_<category>``."""
    return f"{scene_id}_{category}"


def _goal_entry(scene_id: str, obj: SceneObject) -> dict:
    vps = np.asarray(obj.view_points, dtype=np.float64).reshape(-1, 2)
    return {
        "object_id": int(obj.id),
        "object_name": f"{obj.category}_{int(obj.id)}",
        "object_category": obj.category,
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
    for ep in episodes:
        if ep.scene_id not in objects_by_scene:
            raise ValueError(
                f"episode {ep.episode_id!r}: no objects given for scene {ep.scene_id!r}"
            )
        key = goals_key(ep.scene_id, ep.goal_category)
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
                "object_category": ep.goal_category,
                "info": {
                    "geodesic_distance": ep.geodesic_distance,
                    "euclidean_distance": ep.euclidean_distance,
                },
                "goals": [],
                "start_room": None,
                "shortest_paths": None,
                "compassnav": {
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
    doc = {
        "episodes": out,
        "goals_by_category": goals_by_category,
        "category_to_task_category_id": dict(CATEGORY_TO_TASK_ID),
        "category_to_scene_annotation_category_id": dict(CATEGORY_TO_TASK_ID),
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


def _parse_episode(raw: dict, goals_by_category: dict) -> Episode:
    scene_id, category = str(raw["scene_id"]), str(raw["object_category"])
    key = goals_key(scene_id, category)
    if key not in goals_by_category:
        raise ValueError(f"no goals_by_category entry {key!r}")
    goal_list = goals_by_category[key]
    ext = raw.get("compassnav") or {}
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
    info = raw.get("info") or {}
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
    "CATEGORY_TO_TASK_ID",
    "GOAL_CATEGORIES",
    "EpisodeFileError",
    "facing_yaw",
    "goals_key",
    "load_episodes",
    "sample_iin_episodes",
    "sample_objectnav_episodes",
    "save_episodes",
]
