"""Episode sets over many scenes of a split: what ``compassnav sim episodes`` writes and
what data generation and evaluation read.

Episodes are spread round-robin over the first ``num_scenes`` scenes of the split; each
scene's episodes come from a seed derived from (set seed, scene index), so a set is the
same whatever order scenes are processed in.
"""

from __future__ import annotations

from pathlib import Path

from compassnav.sim.config import SimConfig
from compassnav.sim.episode_files import save_episodes
from compassnav.sim.episodes import TASKS, sample_iin_episodes, sample_objectnav_episodes
from compassnav.sim.procedural.scenes import scene_id, split_size
from compassnav.sim.procedural.simulator import build_house
from compassnav.sim.types import Episode, SceneObject

SCENE_SEED_STRIDE = 1_000_003  # a prime: set seeds and scene indices never collide


def _per_scene_counts(count: int, num_scenes: int) -> list[int]:
    base, extra = divmod(count, num_scenes)
    return [base + (1 if i < extra else 0) for i in range(num_scenes)]


def sample_episode_set(
    task: str, split: str, count: int, seed: int, config: SimConfig | None = None, num_scenes: int = 10
) -> tuple[list[Episode], dict[str, list[SceneObject]]]:
    """``count`` episodes of ``task`` over the first ``num_scenes`` scenes of ``split``.

    Returns the episodes (ordered scene by scene) and the objects of each scene used.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    if count < 1:
        raise ValueError(f"episode count must be positive, got {count}")
    config = config or SimConfig()
    num_scenes = max(1, min(num_scenes, split_size(split), count))
    sampler = sample_objectnav_episodes if task == "objectnav" else sample_iin_episodes
    episodes: list[Episode] = []
    objects: dict[str, list[SceneObject]] = {}
    for index, n in enumerate(_per_scene_counts(count, num_scenes)):
        if n == 0:
            continue
        sid = scene_id(split, index)
        house = build_house(sid, config, build_mesh=False)
        episodes.extend(
            sampler(
                sid, house.navgrid, house.objects, n, seed * SCENE_SEED_STRIDE + index, config.episodes,
                success_distance=config.success_distance,
            )
        )
        objects[sid] = house.objects
    return episodes, objects


def build_episode_set(
    task: str, split: str, count: int, seed: int, out: Path, config: SimConfig | None = None, num_scenes: int = 10
) -> tuple[Path, int]:
    """Sample an episode set and save it as habitat-style json.gz; returns (path, count)."""
    episodes, objects = sample_episode_set(task, split, count, seed, config, num_scenes)
    return save_episodes(out, episodes, objects), len(episodes)
