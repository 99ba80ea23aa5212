"""``run_eval``: episodes -> workers -> ``episodes.jsonl`` -> ``results.json`` + table.

Episodes run in-process (``workers=1``), in ``spawn``ed worker processes (each builds one
:class:`~compassnav.eval.episode.EpisodeEvaluator` and keeps it), or as Ray tasks
(``ray_address``; ``"local"`` starts a local Ray with ``workers`` CPUs). Every finished
episode is appended to ``episodes.jsonl`` at once, so a kill loses only the episodes in
flight and ``resume`` reruns exactly those; the aggregates are rebuilt from the file in
episode order, so they do not depend on the mode or on completion order. An episode that
raises stops the run with its error (nothing already written is lost).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from compassnav.eval.config import EvalConfig
from compassnav.eval.results import aggregate, markdown_table
from compassnav.eval.store import EpisodeStore, write_json

RESULTS_FILE = "results.json"
TABLE_FILE = "results.md"
RENDER_THREADS_ENV = "LP_NUM_THREADS"  # llvmpipe threads per worker (as data.parallel)
WINDOW_PER_WORKER = 2


class WorkerDied(RuntimeError):
    """A worker process exited abnormally; rerun with --resume to continue."""


_EVALUATOR = None


def _init(cfg_json: str, out: str, threads: int) -> None:
    global _EVALUATOR
    from compassnav.eval.episode import EpisodeEvaluator  # noqa: PLC0415

    os.environ.setdefault(RENDER_THREADS_ENV, str(max(1, threads)))
    _EVALUATOR = EpisodeEvaluator(EvalConfig.model_validate_json(cfg_json), Path(out))


def _run_one(index: int) -> dict[str, Any]:
    assert _EVALUATOR is not None, "worker not initialised"
    return _EVALUATOR.run(index)


def _ray_one(cfg_json: str, out: str, index: int) -> dict[str, Any]:
    global _EVALUATOR
    if _EVALUATOR is None or _EVALUATOR.cfg.model_dump_json() != cfg_json:
        _init(cfg_json, out, 1)
    return _run_one(index)


def _in_process(cfg: EvalConfig, out: Path, todo: list[int]) -> Iterator[dict[str, Any]]:
    from compassnav.eval.episode import EpisodeEvaluator  # noqa: PLC0415

    ev = EpisodeEvaluator(cfg, out)
    try:
        for i in todo:
            yield ev.run(i)
    finally:
        ev.close()


def _processes(cfg: EvalConfig, out: Path, todo: list[int], workers: int) -> Iterator[dict[str, Any]]:
    threads = (os.cpu_count() or 1) // workers
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init,
                             initargs=(cfg.model_dump_json(), str(out), threads)) as pool:
        pending: set = set()
        queue = list(todo)
        try:
            while queue or pending:
                while queue and len(pending) < WINDOW_PER_WORKER * workers:
                    pending.add(pool.submit(_run_one, queue.pop(0)))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
        except BrokenProcessPool as exc:
            raise WorkerDied(f"a worker process died ({exc}); rerun with --resume to continue") from exc


def _ray(cfg: EvalConfig, out: Path, todo: list[int], workers: int, address: str) -> Iterator[dict[str, Any]]:
    try:
        import ray  # noqa: PLC0415
    except ImportError as exc:
        raise RuntimeError("--ray-address needs Ray: pip install 'compassnav[ray]'") from exc
    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(_ray_one)
        cfg_json = cfg.model_dump_json()
        pending = [task.remote(cfg_json, str(out), i) for i in todo]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield from ray.get(done)
    finally:
        if started:
            ray.shutdown()


def run_eval(cfg: EvalConfig, episodes: int, out: str | Path, *, workers: int = 1, ray_address: str | None = None,
             resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Evaluate ``episodes`` episodes into ``out``; returns the aggregated results."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    out = Path(out)
    config = {**cfg.model_dump(mode="json"), "episodes": int(episodes)}
    store = EpisodeStore(out, config, resume)
    todo = [i for i in range(episodes) if i not in store.done()]
    if not todo:  # a resumed run that had finished: only the aggregates are rebuilt
        stream: Iterator[dict[str, Any]] = iter(())
    elif ray_address:
        stream = _ray(cfg, out, todo, workers, ray_address)
    elif workers > 1 and len(todo) > 1:
        stream = _processes(cfg, out, todo, min(workers, len(todo)))
    else:
        stream = _in_process(cfg, out, todo)
    with _progress(progress, episodes, episodes - len(todo)) as advance:
        for result in stream:
            store.append(result)
            advance(result)
    rows = [r for r in store.ordered() if r["index"] < episodes]
    results = aggregate(rows, config)
    write_json(out / RESULTS_FILE, results)
    (out / TABLE_FILE).write_text(markdown_table(results), encoding="utf-8")
    return results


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
