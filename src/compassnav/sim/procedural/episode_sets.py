"""Episode sets over the scenes of a split: what ``compassnav sim episodes`` writes, for data
generation and evaluation to read back (``episodes_file``).

A set of ``count`` episodes is episodes ``0 .. count - 1`` of the split under the one
addressing every command shares (:func:`compassnav.sim.episodes.split_episode`): episode
``u`` is episode ``u % k`` of scene ``scene_offset + u // k``, sampled with the set's seed.
So ``eval run`` over the file and ``eval run`` without it (same ``episodes_per_scene``,
``scene_offset`` and seed) run the same episodes, and ``decide --episode`` with any of the
file's episode ids runs that episode.
"""

from __future__ import annotations

import math
from pathlib import Path

from compassnav.sim.config import SimConfig
from compassnav.sim.episode_files import save_episodes
from compassnav.sim.episodes import (
    EPISODES_PER_SCENE,
    TASKS,
    episode_address,
    sample_iin_episodes,
    sample_objectnav_episodes,
)
from compassnav.sim.procedural.scenes import scene_id, split_size
from compassnav.sim.procedural.simulator import build_house
from compassnav.sim.types import Episode, SceneObject


def per_scene_for(count: int, num_scenes: int | None, per_scene: int | None) -> int:
    """Episodes per scene of a set: ``per_scene`` as given, or enough to fit ``count`` into
    ``num_scenes`` scenes, or :data:`~compassnav.sim.episodes.EPISODES_PER_SCENE`."""
    if num_scenes is not None and per_scene is not None:
        raise ValueError("give the number of scenes or the episodes per scene, not both")
    if num_scenes is not None:
        if num_scenes < 1:
            raise ValueError(f"number of scenes must be positive, got {num_scenes}")
        return max(1, math.ceil(count / num_scenes))
    k = EPISODES_PER_SCENE if per_scene is None else per_scene
    if k < 1:
        raise ValueError(f"episodes per scene must be positive, got {k}")
    return k


def sample_episode_set(
    task: str, split: str, count: int, seed: int, config: SimConfig | None = None, num_scenes: int | None = None,
    *, per_scene: int | None = None, scene_offset: int = 0,
) -> tuple[list[Episode], dict[str, list[SceneObject]]]:
    """Episodes ``0 .. count - 1`` of ``task`` in ``split`` (``per_scene`` per scene from scene
    ``scene_offset``; ``num_scenes`` instead: as many per scene as fit ``count`` into that many).

    Returns the episodes (in index order, scene by scene) and the objects of each scene used.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    if count < 1:
        raise ValueError(f"episode count must be positive, got {count}")
    config = config or SimConfig()
    k = per_scene_for(count, num_scenes, per_scene)
    last, _ = episode_address(count - 1, k, scene_offset)
    if last >= split_size(split):
        raise ValueError(f"{count} episodes at {k} per scene from scene {scene_offset} need scene {last} of split "
                         f"{split!r}, which has {split_size(split)}")
    sampler = sample_objectnav_episodes if task == "objectnav" else sample_iin_episodes
    episodes: list[Episode] = []
    objects: dict[str, list[SceneObject]] = {}
    for pos in range(scene_offset, last + 1):
        n = min(k, count - len(episodes))  # a scene's first n episodes are those of any larger sample
        sid = scene_id(split, pos)
        house = build_house(sid, config, build_mesh=False)
        episodes.extend(sampler(sid, house.navgrid, house.objects, n, seed, config.episodes,
                                success_distance=config.success_distance))
        objects[sid] = house.objects
    return episodes, objects


def build_episode_set(
    task: str, split: str, count: int, seed: int, out: Path, config: SimConfig | None = None,
    num_scenes: int | None = None, *, per_scene: int | None = None, scene_offset: int = 0,
) -> tuple[Path, list[Episode]]:
    """Sample an episode set and save it as habitat-style json.gz; returns (path, episodes)."""
    episodes, objects = sample_episode_set(task, split, count, seed, config, num_scenes, per_scene=per_scene,
                                           scene_offset=scene_offset)
    return save_episodes(out, episodes, objects), episodes
