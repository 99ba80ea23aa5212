"""``run_eval``: episodes -> workers -> ``episodes.jsonl`` -> ``results.json`` + table.

Episodes are jobs of the shared worker pool (:mod:`compassnav.workers`): in-process
(``workers=1``), in ``spawn``ed worker processes (each builds one
:class:`~compassnav.eval.episode.EpisodeEvaluator` and keeps it), or as Ray tasks
(``ray_address``; ``"local"`` starts a local Ray with ``workers`` CPUs, a cluster address
is probed before anything is written), with the pool's SIGINT shielding, windowing and
termination of workers on an interrupt. Every finished
episode is appended to ``episodes.jsonl`` at once, so a kill loses only the episodes in
flight and ``resume`` reruns exactly those; the aggregates are rebuilt from the file in
episode order, so they do not depend on the mode or on completion order. An episode that
raises stops the run with its error (nothing already written is lost).

Credits (:mod:`compassnav.sim.assets.credits`): each line lists the catalog ``models`` its
scene showed (from the house the worker's simulator built), and the run's
``results.json`` (``attribution``), ``ATTRIBUTION.md`` and ``results.md`` credit their
union; a line written before lines listed them is looked up by its scene once.
"""

from __future__ import annotations

from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from compassnav.data.lock import exclusive
from compassnav.data.provenance import asset_source
from compassnav.eval.config import EvalConfig
from compassnav.eval.results import aggregate, markdown_table
from compassnav.eval.store import ASSET_SOURCE_KEY, EpisodeStore, write_json, write_text
from compassnav.sim.assets.credits import (
    ATTRIBUTION_FILE,
    ATTRIBUTION_KEY,
    attribution_markdown,
    credits_record,
    is_catalog,
)
from compassnav.workers import RunnerSpec, WorkerDied, check_ray_address, run_pool

if TYPE_CHECKING:
    from compassnav.eval.episode import EpisodeEvaluator

__all__ = ["RESULTS_FILE", "TABLE_FILE", "WorkerDied", "run_eval"]

RESULTS_FILE = "results.json"
TABLE_FILE = "results.md"


def _evaluator(cfg_json: str, out: str) -> EpisodeEvaluator:
    """A worker's runner (module level, so a :class:`RunnerSpec` naming it pickles); the
    evaluator's module loads the policy stack, so only a worker imports it."""
    from compassnav.eval.episode import EpisodeEvaluator  # noqa: PLC0415

    return EpisodeEvaluator(EvalConfig.model_validate_json(cfg_json), Path(out))


def check_episode_count(cfg: EvalConfig, episodes: int) -> None:
    """Refuse more episodes than the split (or the episodes file) holds, before anything is
    written: ``--episodes 10**12`` grew memory by ~180 MB/s building its index list."""
    if cfg.episodes_file:
        from compassnav.sim.episode_files import load_episodes  # noqa: PLC0415

        available, where = len(load_episodes(cfg.episodes_file)), f"{cfg.episodes_file} holds"
    else:
        from compassnav.sim.factory import make_simulator  # noqa: PLC0415

        sim = make_simulator(cfg.sim)  # loads no scene: only its catalogue is read
        try:
            scenes = len(sim.scenes(cfg.split))
        finally:
            sim.close()
        available = max(0, scenes - cfg.scene_offset) * cfg.episodes_per_scene
        where = (f"split {cfg.split!r} has {scenes} scenes; from scene {cfg.scene_offset} at "
                 f"{cfg.episodes_per_scene} per scene that is")
    if episodes > available:
        raise ValueError(f"--episodes {episodes}: {where} {available} episodes; lower --episodes"
                         + ("" if cfg.episodes_file else " or raise episodes_per_scene"))


def run_eval(cfg: EvalConfig, episodes: int, out: str | Path, *, workers: int = 1, ray_address: str | None = None,
             resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Evaluate ``episodes`` episodes into ``out``; returns the aggregated results."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if ray_address:
        check_ray_address(ray_address)  # seconds, before the run directory is touched
    check_episode_count(cfg, episodes)
    out = Path(out)
    with exclusive(out, "evaluation"):  # a --resume beside a running run would double every line
        return _evaluate(cfg, episodes, out, workers, ray_address, resume, progress)


def _evaluate(cfg: EvalConfig, episodes: int, out: Path, workers: int, ray_address: str | None, resume: bool,
              progress: bool) -> dict[str, Any]:
    config = {**cfg.model_dump(mode="json"), "episodes": int(episodes)}
    assets = asset_source(cfg.sim)
    if assets is not None:  # what the houses show: a resumed run must show the same (EpisodeStore)
        config[ASSET_SOURCE_KEY] = assets
    store = EpisodeStore(out, config, resume)
    todo = [i for i in range(episodes) if i not in store.done()]
    # a resumed run that had finished runs nothing: only the aggregates are rebuilt
    stream: Iterator[dict[str, Any]] = run_pool(RunnerSpec(_evaluator, (cfg.model_dump_json(), str(out))), todo,
                                                workers, ray_address) if todo else iter(())
    with _progress(progress, episodes, episodes - len(todo)) as advance:
        for result in stream:
            store.append(result)
            advance(result)
    rows = [r for r in store.ordered() if r["index"] < episodes]
    results = aggregate(rows, config)
    results[ATTRIBUTION_KEY] = credits_record(assets, (m for r in rows for m in _line_models(r, cfg)))
    write_text(out / ATTRIBUTION_FILE, attribution_markdown(results[ATTRIBUTION_KEY]))  # before the results
    write_json(out / RESULTS_FILE, results)
    write_text(out / TABLE_FILE, markdown_table(results) + "\n" + attribution_markdown(results[ATTRIBUTION_KEY], 2))
    return results


def _line_models(row: dict[str, Any], cfg: EvalConfig) -> tuple[str, ...]:
    """The catalog models an episode line's scene showed: the line's own list, or (a line
    written before lines listed them) its scene's house, looked up once per scene."""
    if isinstance(row.get("models"), list):
        return tuple(row["models"])
    return _scene_models_by_id(row["scene_id"], cfg.sim.model_dump_json())


@lru_cache(maxsize=256)
def _scene_models_by_id(scene_id: str, sim_json: str) -> tuple[str, ...]:
    from compassnav.sim.config import SimConfig  # noqa: PLC0415

    sim = SimConfig.model_validate_json(sim_json)
    if sim.backend != "procedural" or not is_catalog(asset_source(sim)):
        return ()
    from compassnav.sim.procedural.simulator import build_house  # noqa: PLC0415

    return build_house(scene_id, sim, build_mesh=False).models


class _progress:
    """A rich progress bar with the success rate so far and the ETA (silent when off)."""

    def __init__(self, enabled: bool, total: int, done: int) -> None:
        self.enabled, self.total, self.done = enabled, total, done
        self.session = self.successes = 0  # episodes finished (and succeeded) in this session
        self.bar = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import (  # noqa: PLC0415
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(TextColumn("eval"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                                TextColumn("ETA"), TimeRemainingColumn())
            self.bar.start()
            self.task = self.bar.add_task("", total=self.total, completed=self.done)
        return self.advance

    def advance(self, result: dict[str, Any]) -> None:
        self.session += 1
        self.successes += int(result["success"])
        if self.bar is not None:
            self.bar.update(self.task, advance=1, description=f"success {self.successes}/{self.session}")

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()
