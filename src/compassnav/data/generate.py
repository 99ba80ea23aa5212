"""``generate_dataset``: GenData units -> resumable sharded writer (what the CLI runs).

Kept apart from the agent so the orchestration (which units are pending, how results
reach the writer, what the manifest records) reads in one place.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from compassnav.data.config import GenDataConfig
from compassnav.data.lock import exclusive
from compassnav.data.parallel import check_ray_address, episodes_from_file, run_units
from compassnav.data.provenance import asset_source, environment
from compassnav.data.writer import DatasetWriter, UnitResult

MAX_SEED = 2**63 - 1
"""Seeds are stored as int64 in every sample's provenance: a larger one cannot be written."""
MAX_WORKERS_PER_CPU = 4
"""More local worker processes than this per core only costs memory (~300 MB each)."""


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


def check_run_arguments(seed: int, workers: int = 1, ray_address: str | None = None) -> None:
    """Refuse what would fail only after generating (a seed int64 cannot hold), what
    would exhaust the machine (thousands of worker processes), and an unreachable Ray
    cluster: up front, before the output directory is touched."""
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"--seed must be in 0..{MAX_SEED} (2**63 - 1: it is stored as int64), got {seed}")
    limit = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if workers < 1 or (workers > limit and not ray_address):
        raise ValueError(f"--workers must be in 1..{limit} ({MAX_WORKERS_PER_CPU} per CPU core), got {workers}")
    if ray_address:
        check_ray_address(ray_address)


def first_scene_render_info(cfg: GenDataConfig) -> dict[str, str | None]:
    """``sim.render_info()`` of a simulator built from ``cfg.sim`` with the run's first
    scene loaded (the renderer is chosen when a scene loads), or without loading one where
    the backend can say (:func:`~compassnav.sim.factory.render_info_without_scene`)."""
    from compassnav.sim.factory import make_simulator, render_info_without_scene  # noqa: PLC0415

    known = render_info_without_scene(cfg.sim)
    if known is not None:
        return known
    sim = make_simulator(cfg.sim)
    try:
        first = episodes_from_file(cfg.episodes_file, cfg.sim)[0].scene_id if cfg.episodes_file else sim.scenes(cfg.split)[cfg.scene_offset]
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
    loaded (:func:`first_scene_render_info`; the procedural backend is probed without a
    house), the same choice and fallback the workers make.

    ``on_unit(result, done, total)`` is called after each unit (progress bars). With an
    episodes file, ``episodes`` is capped at the file's length; without one, the units
    must fit the split's scenes (:func:`check_units_fit_split`, a ``ValueError``).
    ``out`` is locked for the run (:mod:`compassnav.data.lock`).
    """
    check_run_arguments(seed, workers, ray_address)
    with exclusive(out, "run"):
        return _generate_locked(cfg, episodes, seed, out, workers, ray_address, resume, on_unit, render)


def _generate_locked(cfg: GenDataConfig, episodes: int, seed: int, out: str | Path, workers: int,
                     ray_address: str | None, resume: bool, on_unit: Callable[[UnitResult, int, int], None] | None,
                     render: dict[str, str | None] | None) -> dict[str, Any]:
    if cfg.episodes_file:
        episodes = min(episodes, len(episodes_from_file(cfg.episodes_file)))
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
        environment=environment(render, asset_source(cfg.sim)),
    )
    pending = writer.pending_units()
    done = episodes - len(pending)
    workers = max(1, min(workers, len(pending)))  # a process per pending unit at most
    writer.run.update(workers=workers, ray=bool(ray_address), units_run=len(pending))
    for result in run_units(cfg, seed, pending, workers=workers, ray_address=ray_address):
        writer.add(result)
        done += 1
        if on_unit is not None:
            on_unit(result, done, episodes)
    return writer.close()
