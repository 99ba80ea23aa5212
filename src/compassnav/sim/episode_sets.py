"""Episode sets on any backend's scenes: what ``compassnav sim episodes`` writes when the
scenes are not the embedded procedural houses (``sim.backend=glb``).

The set is the one every command numbers (:func:`compassnav.sim.episodes.split_episode`):
episode ``u`` is episode ``u % k`` of scene ``scene_offset + u // k`` of the split, drawn
from that scene's sample for the seed (:func:`~compassnav.sim.episodes.scene_episodes`), so
``eval run`` with the file and ``eval run`` without it run the same episodes. The procedural
houses have a faster path that builds no mesh (:mod:`compassnav.sim.procedural.episode_sets`).
"""

from __future__ import annotations

from compassnav.sim.config import EpisodeConfig
from compassnav.sim.episodes import episode_address, scene_episodes
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, SceneObject


def simulator_episode_set(
    sim: Simulator, task: str, split: str, count: int, seed: int, config: EpisodeConfig, *, per_scene: int,
    scene_offset: int = 0,
) -> tuple[list[Episode], dict[str, list[SceneObject]]]:
    """Episodes ``0 .. count - 1`` of ``split`` on ``sim``'s scenes and the objects of each
    scene used (for the goals of the file). Raises ValueError when the split has too few scenes."""
    if count < 1 or per_scene < 1:
        raise ValueError(f"episode count and episodes per scene must be positive, got {count} and {per_scene}")
    scenes = sim.scenes(split)
    last, _ = episode_address(count - 1, per_scene, scene_offset)
    if last >= len(scenes):
        raise ValueError(f"{count} episodes at {per_scene} per scene from scene {scene_offset} need scene {last} of "
                         f"split {split!r}, which has {len(scenes)}")
    cache = DistanceFieldCache()
    episodes: list[Episode] = []
    objects: dict[str, list[SceneObject]] = {}
    for pos in range(scene_offset, last + 1):
        n = min(per_scene, count - len(episodes))  # a scene's first n episodes are those of any larger sample
        episodes.extend(scene_episodes(sim, scenes[pos], task, n, seed, config, cache))
        objects[scenes[pos]] = list(sim.objects)
    return episodes, objects
