"""ObjectNav and Instance-Image-Goal episodes: sampling, and habitat's json.gz interchange.

Sampling follows habitat-lab's ObjectNav dataset generation: a navigable start with a random
heading, a goal category present in the scene, and a start-to-goal geodesic distance (to the
nearest view point of any instance) inside ``[min_geodesic_m, max_geodesic_m]`` (habitat's
generator uses 1-30 m), and a start that is not already a success: min(geodesic, Euclidean)
distance to the goal set at least the success distance (success is measured on that minimum,
so a start 0.7 m from a view point through a wall would score success and SPL 1 with no step). Geodesic distance comes from :mod:`compassnav.sim.geodesic`, one field
per goal set. Instance-Image-Goal (Krantz et al., habitat's InstanceImageNav) fixes one
instance and adds the pose its goal image is rendered from: a view point facing the object.

Addressing is one for every command (:func:`split_episode`; docs/architecture.md, "Episode
addressing"): episode ``u`` of a split is episode ``u % k`` of scene ``u // k``, and an episode
id ``SCENE:TASK:SEED:J`` (:class:`EpisodeRef`) names one episode on its own.

Saving and loading in habitat's ObjectNav json.gz layout is :mod:`compassnav.sim.episode_files`.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compassnav.sim.config import EpisodeConfig, SimConfig
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import GOAL_CATEGORIES, Episode, Pose, SceneObject, wrap_angle

CATEGORY_TO_TASK_ID: dict[str, int] = {
    # habitat-lab objectnav_hm3d_v2 ids (chair 0, bed 1, plant 2, toilet 3, tv_monitor 4, sofa 5),
    # keyed by our category names; episode_files writes habitat's names ("plant") into files.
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

DEFAULT_SUCCESS_DISTANCE: float = SimConfig.model_fields["success_distance"].default
"""Success radius the samplers keep starts outside of unless told otherwise (the simulator's
default ``success_distance``, the paper's 1 m); pass ``SimConfig.success_distance``."""

GOAL_IMAGE_MIN_DISTANCE_QUANTILE = 0.5
"""IIN goal images are taken from the farther half of the instance's view points, so the
object fits the frame (view points lie within 1 m; a bed seen from 0.3 m fills the image)."""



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
    success_distance: float,
) -> list[Episode]:
    if count < 0:
        raise ValueError(f"episode count must be >= 0, got {count}")
    if config.min_geodesic_m > config.max_geodesic_m:
        raise ValueError(
            f"min_geodesic_m {config.min_geodesic_m} > max_geodesic_m {config.max_geodesic_m}"
        )
    if not success_distance > 0.0:
        raise ValueError(f"success_distance must be > 0, got {success_distance}")
    rng = _rng(scene_id, seed, task)
    free_pts = navgrid.free_points()
    if len(free_pts) == 0:
        raise ValueError(f"scene {scene_id!r} has no navigable cell")
    goal_points = [_view_points(objs) for _, objs in goal_sets]
    fields = [cache.get(navgrid, pts) for pts in goal_points]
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
            in_band = (d >= config.min_geodesic_m) & (d <= config.max_geodesic_m)
            not_done = np.minimum(d, _euclidean(starts[sel], goal_points[k])) >= success_distance
            goals[sel[~(in_band & not_done)]] = -1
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
            f"distance in [{config.min_geodesic_m}, {config.max_geodesic_m}] m and at least "
            f"{success_distance} m (geodesic and Euclidean) from the goal"
        )
    return episodes


def _euclidean(points: np.ndarray, goal_points: np.ndarray) -> np.ndarray:
    """(N,) straight-line metres from each of ``points`` to the nearest of ``goal_points``."""
    diff = points[:, None, :] - goal_points[None, :, :]
    return np.sqrt(np.min(np.einsum("ngk,ngk->ng", diff, diff), axis=1))


def _make_episode(task, scene_id, goal_set, field, start, yaw, index, seed, rng) -> Episode:
    category, objs = goal_set
    vps = _view_points(objs)
    pose = Pose(float(start[0]), float(start[1]), wrap_angle(float(yaw)))
    geo = float(field.lookup(start[None])[0])
    euclid = float(_euclidean(np.asarray(start, dtype=np.float64)[None], vps)[0])
    image_pose = _goal_image_pose(objs[0], rng) if task == "iin" else None
    return Episode(
        episode_id=str(EpisodeRef(scene_id, task, int(seed), index)),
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
    success_distance: float = DEFAULT_SUCCESS_DISTANCE,
) -> list[Episode]:
    """``count`` ObjectNav episodes in one scene, deterministic in ``seed``.

    The goal category is drawn uniformly among ``categories`` present (with view points and
    reachable) in the scene; its goal set is every view point of every instance. Starts lie
    at least ``success_distance`` (geodesic and Euclidean) from the goal set: pass the
    simulator's ``SimConfig.success_distance``. ``cache`` (shared across calls) is used
    as given, even while empty.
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
        config if config is not None else EpisodeConfig(),
        cache if cache is not None else DistanceFieldCache(),
        success_distance,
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
    success_distance: float = DEFAULT_SUCCESS_DISTANCE,
) -> list[Episode]:
    """``count`` Instance-Image-Goal episodes: one goal instance each, drawn uniformly among the
    scene's instances of ``categories``; ``goal_image_pose`` faces the instance from one of its
    view points (the simulator renders the goal image there). ``success_distance`` and
    ``cache`` as in :func:`sample_objectnav_episodes`."""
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
        config if config is not None else EpisodeConfig(),
        cache if cache is not None else DistanceFieldCache(),
        success_distance,
    )


# -- addressing: one meaning of "episode u of a split" for every command -------------------

EPISODES_PER_SCENE = 2
"""k of the addressing: episode ``u`` of a split is episode ``u % k`` of scene ``u // k``
(``eval run``'s default ``episodes_per_scene``; docs/architecture.md, "Episode addressing")."""


@dataclass(frozen=True)
class EpisodeRef:
    """What an episode id says: ``<scene_id>:<task>:<seed>:<index within the scene>``.

    An id names one episode whatever ``episodes_per_scene`` a run used: a scene's episodes
    are drawn in order from one stream, so its ``j``-th episode is the same in any sample of
    more than ``j`` episodes (:func:`scene_episodes`)."""

    scene_id: str
    task: str
    seed: int
    index: int

    def __str__(self) -> str:
        return f"{self.scene_id}:{self.task}:{self.seed}:{self.index:05d}"

    @classmethod
    def parse(cls, text: str) -> EpisodeRef:
        parts = text.rsplit(":", 3)
        if len(parts) != 4 or not parts[0] or parts[1] not in TASKS or not (parts[2].isdigit() and parts[3].isdigit()):
            raise ValueError(f"episode id {text!r}: expected SCENE:TASK:SEED:INDEX with TASK one of {TASKS}, "
                             "e.g. procedural/val/00000:objectnav:0:00001")
        return cls(parts[0], parts[1], int(parts[2]), int(parts[3]))


def episode_address(index: int, per_scene: int = EPISODES_PER_SCENE, scene_offset: int = 0) -> tuple[int, int]:
    """(scene position in the split, episode index within that scene) of episode ``index``."""
    if index < 0 or per_scene < 1 or scene_offset < 0:
        raise ValueError(f"episode {index}, {per_scene} per scene, scene offset {scene_offset}: "
                         "expected index >= 0, per scene >= 1, offset >= 0")
    return scene_offset + index // per_scene, index % per_scene


def scene_episodes(sim: Simulator, scene_id: str, task: str, count: int, seed: int, config: EpisodeConfig,
                   cache: DistanceFieldCache | None = None) -> list[Episode]:
    """The first ``count`` episodes of ``task`` in scene ``scene_id`` for ``seed`` (loads the
    scene): the sample every command draws a scene's episodes from."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    sim.load_scene(scene_id)
    sampler = sample_objectnav_episodes if task == "objectnav" else sample_iin_episodes
    return sampler(scene_id, sim.navgrid, sim.objects, count, seed, config, cache=cache,
                   success_distance=sim.success_distance)


def split_episode(sim: Simulator, split: str, index: int, task: str, seed: int, config: EpisodeConfig,
                  cache: DistanceFieldCache | None = None, *, per_scene: int = EPISODES_PER_SCENE,
                  scene_offset: int = 0) -> Episode:
    """Episode ``index`` of ``split``: episode ``index % per_scene`` of scene ``scene_offset +
    index // per_scene``, as ``eval run`` numbers them (``sim episodes``, ``decide``,
    ``sim-robot`` and a server's ``oracle_episode`` too)."""
    pos, j = episode_address(index, per_scene, scene_offset)
    scenes = sim.scenes(split)
    if pos >= len(scenes):
        raise ValueError(f"episode {index} ({per_scene} per scene from scene {scene_offset}) needs scene {pos} "
                         f"of split {split!r}, which has {len(scenes)} (0..{len(scenes) - 1})")
    return scene_episodes(sim, scenes[pos], task, j + 1, seed, config, cache)[j]


def episode_by_id(sim: Simulator, episode_id: str, config: EpisodeConfig,
                  cache: DistanceFieldCache | None = None) -> Episode:
    """The episode an id names (:class:`EpisodeRef`), re-sampled in its scene."""
    ref = EpisodeRef.parse(episode_id)
    ep = scene_episodes(sim, ref.scene_id, ref.task, ref.index + 1, ref.seed, config, cache)[ref.index]
    if ep.episode_id != str(ref):
        raise ValueError(f"episode id {episode_id!r} resolved to {ep.episode_id!r}")
    return ep


def resolve_episode(sim: Simulator, split: str, episode: str, task: str, seed: int, config: EpisodeConfig,
                    cache: DistanceFieldCache | None = None) -> Episode:
    """``--episode`` of the CLI: an index (:func:`split_episode` of ``split``, ``task`` and
    ``seed``) or an episode id (which carries its own scene, task and seed)."""
    text = str(episode).strip()
    if text.isdigit():
        return split_episode(sim, split, int(text), task, seed, config, cache)
    return episode_by_id(sim, text, config, cache)


__all__ = [
    "CATEGORY_TO_TASK_ID",
    "DEFAULT_SUCCESS_DISTANCE",
    "EPISODES_PER_SCENE",
    "GOAL_CATEGORIES",
    "TASKS",
    "EpisodeRef",
    "episode_address",
    "episode_by_id",
    "facing_yaw",
    "resolve_episode",
    "sample_iin_episodes",
    "sample_objectnav_episodes",
    "scene_episodes",
    "split_episode",
]
