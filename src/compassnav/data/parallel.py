"""Running generation units in-process, in worker processes, or as Ray tasks.

A unit (episode index) is a pure function of (config, seed, unit), so the three modes
produce the same results; the writer puts them in unit order. Each worker process (or
Ray worker) builds its own simulator once and reuses it (houses and distance fields
stay cached per worker). Processes start with ``spawn``: EGL contexts and numba
threads do not survive ``fork``. Only a declared, deterministic reason to skip a unit
(:class:`UnitSkipped`: the scene has no episode to sample, an episode lacks what its task
needs) becomes a counted skip with its reason in the manifest; any other exception is a
bug or an environment failure and propagates, so it is never hidden among the skips. A
worker process that dies raises :class:`WorkerDied`; an interrupted run (Ctrl-C,
SIGTERM, an error) terminates its workers before it exits. Either way a ``--resume``
rerun continues from the last written shard.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import socket
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

from compassnav.data.config import GenDataConfig
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.sim.episode_files import EpisodeFileError, load_episodes
from compassnav.sim.episodes import sample_iin_episodes, sample_objectnav_episodes
from compassnav.sim.types import Episode


class WorkerDied(RuntimeError):
    """A worker process exited abnormally (killed, out of memory, crashed renderer)."""


class UnitSkipped(Exception):
    """The declared family of expected skips: a unit that deterministically cannot run
    (rerunning gives the same answer), counted in the manifest instead of failing the run."""


class RayUnreachable(ValueError):
    """``--ray-address`` names a cluster that does not answer."""


WORKER_JOIN_S = 5.0
"""How long a terminated worker may take to exit before it is killed."""
RAY_CONNECT_TIMEOUT_S = 3.0
"""How long the up-front TCP probe of a Ray address waits (ray.init would wait ~20 s)."""
RAY_LOCAL_ADDRESSES = ("local", "auto")
RAY_DEFAULT_PORT = 6379


def episodes_from_file(path: str) -> list[Episode]:
    """The episodes of ``episodes_file``; every problem is one :class:`EpisodeFileError`
    naming the file (an empty list included: every unit would fail)."""
    episodes = load_episodes(path)
    if not episodes:
        raise EpisodeFileError(f"episode file {path!r} holds no episodes")
    return episodes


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
                self._episodes_file = episodes_from_file(cfg.episodes_file)
            ep = self._episodes_file[unit]
            if ep.task == "iin" and ep.goal_image_pose is None:
                raise UnitSkipped(f"IIN episode {ep.episode_id} has no goal_image_pose")
            return ep
        k = cfg.episodes_per_scene
        sid = self.sim.scenes(cfg.split)[cfg.scene_offset + unit // k]
        if sid not in self._scene_cache:
            self.sim.load_scene(sid)
            sample = sample_iin_episodes if cfg.task == "iin" else sample_objectnav_episodes
            try:
                eps = sample(sid, self.sim.navgrid, self.sim.objects, k, self.seed, cfg.sim.episodes,
                             cache=self.fields, success_distance=self.sim.success_distance)
            except ValueError as exc:  # the sampler's "no navigable cell / no reachable goal"
                raise UnitSkipped(f"scene {sid}: {exc}") from exc
            self._scene_cache = {sid: eps}  # one scene at a time: units arrive roughly in order
        return self._scene_cache[sid][unit % k]

    def run(self, unit: int) -> UnitResult:
        try:
            ep = self.episode(unit)
        except UnitSkipped as exc:
            return skipped_unit(unit, exc)
        return self.agent.run_episode(ep, unit)

    def close(self) -> None:
        self.sim.close()


def skipped_unit(unit: int, exc: UnitSkipped) -> UnitResult:
    """The result of an expected skip: no samples, the reason kept and counted."""
    return UnitResult(unit, [], UnitStats(unit=unit, skipped=str(exc), filtered={"unit_skipped": 1}))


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
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: one message, not N
    _pin_render_threads(render_threads)
    _RUNNER = UnitRunner(GenDataConfig.model_validate_json(cfg_json), seed)


def _run_in_worker(unit: int) -> UnitResult:
    assert _RUNNER is not None, "worker not initialised"
    return _RUNNER.run(unit)


@contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """Start worker processes with SIGINT ignored (a spawned child inherits the ignore
    from its first instruction on, before the initializer could set it): a terminal's
    Ctrl-C reaches the whole process group, and only the parent should answer it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _windowed(submit: Callable[[int], Future], units: list[int], window: int,
              pending: set[Future] | None = None) -> Iterator[UnitResult]:
    """Results as they complete, at most ``window`` units in flight; ``pending`` holds
    futures already submitted for the first of ``units``."""
    pending = set(pending or ())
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
    window = 2 * workers
    with _workers_ignore_sigint():  # the pool spawns its processes on the first submits
        pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                   initargs=(cfg.model_dump_json(), int(seed), (os.cpu_count() or 1) // workers))

        def submit(u: int) -> Future:
            fut = pool.submit(_run_in_worker, u)
            fut.unit = u  # type: ignore[attr-defined]
            return fut

        first = {submit(u) for u in units[:window]}
    with pool:
        try:
            yield from _windowed(submit, units[window:], window, first)
        except BrokenProcessPool as exc:
            raise WorkerDied(f"a worker process died ({exc}); rerun with --resume to continue") from exc
        except BaseException:  # interrupted, terminated, or the consumer failed: no orphans
            _terminate(pool)
            raise


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop every worker now (``shutdown`` alone would let them finish their units)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(WORKER_JOIN_S)
        if p.is_alive():
            p.kill()
            p.join()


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


def check_ray_address(address: str) -> None:
    """Fail fast (seconds, before any output is touched) when Ray is missing or the
    cluster at ``address`` does not accept a TCP connection."""
    try:
        import ray  # noqa: F401, PLC0415
    except ImportError as exc:
        raise RayUnreachable("--ray-address needs Ray: pip install 'compassnav[ray]'") from exc
    if address in RAY_LOCAL_ADDRESSES:
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, _, port = hostport.rpartition(":")
    if not host:
        host, port = hostport, str(RAY_DEFAULT_PORT)
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=RAY_CONNECT_TIMEOUT_S):
            pass
    except (OSError, ValueError) as exc:
        raise RayUnreachable(f"cannot reach the Ray cluster at --ray-address {address!r}: {exc}") from None


def _run_ray(cfg: GenDataConfig, seed: int, units: list[int], workers: int, address: str) -> Iterator[UnitResult]:
    check_ray_address(address)
    import ray  # noqa: PLC0415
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
