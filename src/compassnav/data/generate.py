"""``generate_dataset``: GenData units -> resumable sharded writer (what the CLI runs).

Kept apart from the agent so the orchestration (which units are pending, how results
reach the writer, what the manifest records) reads in one place.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from compassnav.data.config import GenDataConfig
from compassnav.data.parallel import run_units
from compassnav.data.provenance import environment
from compassnav.data.writer import DatasetWriter, UnitResult

"""What the manifest records as the renderer when the caller did not say (never "auto")."""


class SplitTooSmallError(ValueError):
    """The requested episodes need more scenes than the split has."""


def check_units_fit_split(cfg: GenDataConfig, episodes: int) -> None:
    """Unit ``u`` is episode ``u % episodes_per_scene`` of scene ``scene_offset + u //
    episodes_per_scene``: the last unit's scene must exist in the split."""
    from compassnav.sim.factory import make_simulator  # noqa: PLC0415

    sim = make_simulator(cfg.sim)  # loads no scene: only its catalogue is read
    try:
        size = len(sim.scenes(cfg.split))
    finally:
        sim.close()
    last_scene = cfg.scene_offset + (episodes - 1) // cfg.episodes_per_scene
    if last_scene >= size:
        room = max(0, size - cfg.scene_offset) * cfg.episodes_per_scene
        raise SplitTooSmallError(
            f"{episodes} episodes at {cfg.episodes_per_scene} per scene from scene {cfg.scene_offset} need scenes "
            f"up to index {last_scene}, but split {cfg.split!r} has {size} scenes (0..{size - 1}); "
            f"at most {room} episodes fit: lower --episodes or scene_offset, or raise episodes_per_scene"
        )


def first_scene_render_info(cfg: GenDataConfig) -> dict[str, str | None]:
    """``sim.render_info()`` of a simulator built from ``cfg.sim`` with the run's first
    scene loaded (the renderer is chosen when a scene loads)."""
    from compassnav.sim.episode_files import load_episodes  # noqa: PLC0415
    from compassnav.sim.factory import make_simulator  # noqa: PLC0415

    sim = make_simulator(cfg.sim)
    try:
        first = load_episodes(cfg.episodes_file)[0].scene_id if cfg.episodes_file else sim.scenes(cfg.split)[cfg.scene_offset]
        sim.load_scene(first)
        return dict(sim.render_info())
    finally:
        sim.close()


def generate_dataset(
    cfg: GenDataConfig,
    *,
    episodes: int,
    seed: int,
    out: str | Path,
    workers: int = 1,
    ray_address: str | None = None,
    resume: bool = False,
    on_unit: Callable[[UnitResult, int, int], None] | None = None,
    render: dict[str, str | None] | None = None,
) -> dict[str, Any]:
    """Generate ``episodes`` units into ``out``; returns the final manifest.

    ``render`` is the renderer the simulators draw with (``{"name": "gl" | "ray",
    "driver": ...}``), recorded in the manifest's environment and compared on resume;
    by default it is asked of a simulator built from ``cfg.sim`` with the run's first scene
    loaded (:func:`first_scene_render_info`), the same choice and fallback the workers make.

    ``on_unit(result, done, total)`` is called after each unit (progress bars). With an
    episodes file, ``episodes`` is capped at the file's length; without one, the units
    must fit the split's scenes (:func:`check_units_fit_split`, a ``ValueError``).
    """
    if cfg.episodes_file:
        from compassnav.sim.episode_files import load_episodes  # noqa: PLC0415

        episodes = min(episodes, len(load_episodes(cfg.episodes_file)))
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if not cfg.episodes_file:
        check_units_fit_split(cfg, episodes)
    render = render if render is not None else first_scene_render_info(cfg)
    writer = DatasetWriter(
        out,
        num_units=episodes,
        seed=seed,
        config=cfg.model_dump(mode="json"),
        kind="rft",
        units_per_shard=cfg.units_per_shard,
        resume=resume,
        environment=environment(render),
    )
    pending = writer.pending_units()
    done = episodes - len(pending)
    writer.run.update(workers=workers, ray=bool(ray_address), units_run=len(pending))
    for result in run_units(cfg, seed, pending, workers=workers, ray_address=ray_address):
        writer.add(result)
        done += 1
        if on_unit is not None:
            on_unit(result, done, episodes)
    return writer.close()
