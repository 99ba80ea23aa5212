"""``generate_dataset``: GenData units -> resumable sharded writer (what the CLI runs).

Kept apart from the agent so the orchestration (which units are pending, how results
reach the writer, what the manifest records) reads in one place.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from compassnav.data.config import GenDataConfig
from compassnav.data.parallel import run_units
from compassnav.data.writer import DatasetWriter, UnitResult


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
) -> dict[str, Any]:
    """Generate ``episodes`` units into ``out``; returns the final manifest.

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
    writer = DatasetWriter(
        out,
        num_units=episodes,
        seed=seed,
        config=cfg.model_dump(mode="json"),
        kind="rft",
        units_per_shard=cfg.units_per_shard,
        resume=resume,
    )
    pending = writer.pending_units()
    done = episodes - len(pending)
    t0 = time.perf_counter()
    for result in run_units(cfg, seed, pending, workers=workers, ray_address=ray_address):
        writer.add(result)
        done += 1
        if on_unit is not None:
            on_unit(result, done, episodes)
    writer.extra["last_run"] = {
        "workers": workers,
        "ray": bool(ray_address),
        "units_run": len(pending),
        "seconds": round(time.perf_counter() - t0, 3),
    }
    return writer.close()
