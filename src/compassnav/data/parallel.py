"""Running generation units in-process, in worker processes, or as Ray tasks.

A unit (episode index) is a pure function of (config, seed, unit), so the three modes
produce the same results; the writer puts them in unit order. Each worker process (or
Ray worker) builds its own simulator once and reuses it (houses and distance fields
stay cached per worker). Processes start with ``spawn``: EGL contexts and numba
threads do not survive ``fork``. A unit that raises becomes a counted skip (its error
is kept in the manifest); a worker process that dies raises :class:`WorkerDied`,
after which a ``--resume`` rerun continues from the last written shard.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from compassnav.data.config import GenDataConfig
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.sim.episode_files import load_episodes
from compassnav.sim.episodes import sample_iin_episodes, sample_objectnav_episodes
from compassnav.sim.types import Episode


class WorkerDied(RuntimeError):
    """A worker process exited abnormally (killed, out of memory, crashed renderer)."""


class UnitRunner:
    """Owns one simulator and turns unit indices into :class:`UnitResult`s."""

    def __init__(self, cfg: GenDataConfig, seed: int) -> None:
        from compassnav.data.gendata import GenDataAgent  # noqa: PLC0415
        from compassnav.sim.factory import make_simulator  # noqa: PLC0415
        from compassnav.sim.geodesic import DistanceFieldCache  # noqa: PLC0415

        self.cfg = cfg
        self.seed = int(seed)
        self.sim = make_simulator(cfg.sim)
        self.fields = DistanceFieldCache()
        self.agent = GenDataAgent(self.sim, cfg, self.seed, self.fields)
        self._episodes_file = None
        self._scene_cache: dict[str, list] = {}

    def episode(self, unit: int) -> Episode:
        """Unit ``u``: the u-th episode of ``episodes_file``, or episode ``u % k`` sampled in
        scene ``scene_offset + u // k`` of the split (k = ``episodes_per_scene``)."""
        cfg = self.cfg
        if cfg.episodes_file:
            if self._episodes_file is None:
                self._episodes_file = load_episodes(cfg.episodes_file)
            return self._episodes_file[unit]
        k = cfg.episodes_per_scene
        sid = self.sim.scenes(cfg.split)[cfg.scene_offset + unit // k]
        if sid not in self._scene_cache:
            self.sim.load_scene(sid)
            sample = sample_iin_episodes if cfg.task == "iin" else sample_objectnav_episodes
            eps = sample(sid, self.sim.navgrid, self.sim.objects, k, self.seed, cfg.sim.episodes, cache=self.fields,
                         success_distance=self.sim.success_distance)
            self._scene_cache = {sid: eps}  # one scene at a time: units arrive roughly in order
        return self._scene_cache[sid][unit % k]

    def run(self, unit: int) -> UnitResult:
        try:
            ep = self.episode(unit)
            return self.agent.run_episode(ep, unit)
        except Exception as exc:  # a counted skip, with the reason kept
            msg = f"{type(exc).__name__}: {exc}"
            tb = traceback.format_exc(limit=3)
            return UnitResult(unit, [], UnitStats(unit=unit, error=f"{msg}\n{tb}"[-2000:]))

    def close(self) -> None:
        self.sim.close()


# ---------------------------------------------------------------- process workers
_RUNNER: UnitRunner | None = None


RENDER_THREADS_ENV = "LP_NUM_THREADS"
"""Mesa llvmpipe's rasteriser thread count. One worker process per core renders with one
thread each: N workers x (all cores) threads would oversubscribe the CPU (measured: 2
workers x 2 threads scaled x1.4, 2 x 1 thread scales further)."""


def _pin_render_threads(threads: int) -> None:
    """Set llvmpipe's thread count for GL contexts created later in this process (a user's
    explicit setting wins)."""
    os.environ.setdefault(RENDER_THREADS_ENV, str(max(1, threads)))


def _init_worker(cfg_json: str, seed: int, render_threads: int) -> None:
    global _RUNNER
    _pin_render_threads(render_threads)
    _RUNNER = UnitRunner(GenDataConfig.model_validate_json(cfg_json), seed)


def _run_in_worker(unit: int) -> UnitResult:
    assert _RUNNER is not None, "worker not initialised"
    return _RUNNER.run(unit)


def _windowed(submit: Callable[[int], Future], units: list[int], window: int) -> Iterator[UnitResult]:
    pending: set[Future] = set()
    todo = list(units)
    while todo or pending:
        while todo and len(pending) < window:
            pending.add(submit(todo.pop(0)))
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in sorted(done, key=lambda f: f.unit):  # type: ignore[attr-defined]
            yield fut.result()


def run_units(
    cfg: GenDataConfig,
    seed: int,
    units: list[int],
    workers: int = 1,
    ray_address: str | None = None,
) -> Iterator[UnitResult]:
    """Yield one result per unit (completion order). ``ray_address`` "local" starts a
    local Ray with ``workers`` CPUs; any other value is passed to ``ray.init``."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if ray_address:
        yield from _run_ray(cfg, seed, units, workers, ray_address)
        return
    if workers == 1:
        runner = UnitRunner(cfg, seed)
        try:
            for u in units:
                yield runner.run(u)
        finally:
            runner.close()
        return
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(cfg.model_dump_json(), int(seed), (os.cpu_count() or 1) // workers)) as pool:
        def submit(u: int) -> Future:
            fut = pool.submit(_run_in_worker, u)
            fut.unit = u  # type: ignore[attr-defined]
            return fut

        try:
            yield from _windowed(submit, units, 2 * workers)
        except BrokenProcessPool as exc:
            raise WorkerDied(f"a worker process died ({exc}); rerun with --resume to continue") from exc


# ---------------------------------------------------------------- ray
_RAY_RUNNERS: dict[tuple[str, int], UnitRunner] = {}


def _ray_unit(cfg_json: str, seed: int, unit: int) -> UnitResult:
    """Body of a Ray task; Ray reuses worker processes, so the runner is cached."""
    key = (cfg_json, int(seed))
    if key not in _RAY_RUNNERS:
        _RAY_RUNNERS.clear()
        _pin_render_threads(1)  # one Ray CPU per task
        _RAY_RUNNERS[key] = UnitRunner(GenDataConfig.model_validate_json(cfg_json), seed)
    return _RAY_RUNNERS[key].run(unit)


def _run_ray(cfg: GenDataConfig, seed: int, units: list[int], workers: int, address: str) -> Iterator[UnitResult]:
    try:
        import ray  # noqa: PLC0415
    except ImportError as exc:
        raise RuntimeError("--ray-address needs Ray: pip install 'compassnav[ray]'") from exc
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(_ray_unit)
        cfg_json = cfg.model_dump_json()
        window = max(2, 2 * int(ray.cluster_resources().get("CPU", workers)))
        todo = list(units)
        pending: dict = {}
        while todo or pending:
            while todo and len(pending) < window:
                u = todo.pop(0)
                pending[task.remote(cfg_json, int(seed), u)] = u
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                pending.pop(ref)
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()
