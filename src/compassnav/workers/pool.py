"""One worker pool: items run in-process, in ``spawn``ed worker processes, or as Ray tasks.

Data generation (a unit = an episode that becomes samples) and evaluation (an episode that
becomes measures) fan out the same way, so they share this pool. It lives in its own
package because both ``data`` and ``eval`` import it and it depends on neither (nor on
anything else of compassnav): ``rollout`` is the episode loop, not a process manager, and
a pool there would drag the loop into every importer of the pool.

A job is a :class:`RunnerSpec`: a module-level ``build`` callable and its (picklable)
arguments. Each worker process (or Ray worker) builds its :class:`Runner` once and reuses
it, so simulators, houses and distance fields stay cached per worker; every item is a pure
function of the spec and the item, which is why the results do not depend on the mode or
the worker count (callers order them by item). What the pool guarantees in every mode:

* processes start with ``spawn`` (EGL contexts and numba threads do not survive ``fork``),
  with SIGINT ignored from their first instruction on: a terminal's Ctrl-C reaches the
  whole process group and only the parent answers it (one message, not N);
* at most ``WINDOW_PER_WORKER`` items per worker are in flight (a long run holds no
  thousands of futures, and an interrupt loses only the window);
* a worker that dies raises :class:`WorkerDied`; an interrupted run (Ctrl-C, SIGTERM, a
  failing consumer) terminates its workers before the exception leaves the pool;
* a Ray address is probed up front (:func:`check_ray_address`: seconds, not ray.init's
  ~20 s), before the caller touches any output;
* llvmpipe renders with ``cpu_count // workers`` threads per worker (one per Ray task).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

R = TypeVar("R")
R_co = TypeVar("R_co", covariant=True)


class WorkerDied(RuntimeError):
    """A worker process exited abnormally (killed, out of memory, crashed renderer)."""


class RayUnreachable(ValueError):
    """``--ray-address`` names a cluster that does not answer (or Ray is not installed)."""


WORKER_JOIN_S = 5.0
"""How long a terminated worker may take to exit before it is killed."""
WINDOW_PER_WORKER = 2
"""Items in flight per worker: one running, one queued, so no worker waits for the parent."""
RAY_CONNECT_TIMEOUT_S = 3.0
"""How long the up-front TCP probe of a Ray address waits (ray.init would wait ~20 s)."""
RAY_LOCAL_ADDRESSES = ("local", "auto")
RAY_DEFAULT_PORT = 6379
RAY_MAX_RETRIES = 2
"""Ray reruns a task whose worker died this many times (items are pure, so a rerun is safe)."""

RENDER_THREADS_ENV = "LP_NUM_THREADS"
"""Mesa llvmpipe's rasteriser thread count. One worker process per core renders with one
thread each: N workers x (all cores) threads would oversubscribe the CPU (measured: 2
workers x 2 threads scaled x1.4, 2 x 1 thread scales further)."""


class Runner(Protocol[R_co]):
    """What a worker holds: turns item indices into results, closed when the worker ends."""

    def run(self, item: int) -> R_co: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class RunnerSpec(Generic[R]):
    """How a worker builds its runner: ``build(*args)``. ``build`` must be a module-level
    callable and ``args`` plain values (a config as JSON, a seed, a path), so the spec
    pickles to spawned processes and Ray tasks; equal specs reuse a Ray worker's runner."""

    build: Callable[..., Runner[R]]
    args: tuple[Any, ...] = ()

    def make(self) -> Runner[R]:
        return self.build(*self.args)


def pin_render_threads(threads: int) -> None:
    """Set llvmpipe's thread count for GL contexts created later in this process (a user's
    explicit setting wins)."""
    os.environ.setdefault(RENDER_THREADS_ENV, str(max(1, threads)))


def run_pool(spec: RunnerSpec[R], items: Sequence[int], workers: int, ray_address: str | None = None) -> Iterator[R]:
    """Yield one result per item, in completion order. ``workers`` processes (in-process
    when one is enough), or Ray tasks when ``ray_address`` is given: ``"local"`` starts a
    local Ray with ``workers`` CPUs; any other value is passed to ``ray.init``."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    items = [int(i) for i in items]
    if ray_address:
        yield from _run_ray(spec, items, workers, ray_address)
    elif not items:
        return
    elif min(workers, len(items)) == 1:
        yield from _run_in_process(spec, items)
    else:
        yield from _run_processes(spec, items, min(workers, len(items)))


def _run_in_process(spec: RunnerSpec[R], items: list[int]) -> Iterator[R]:
    runner = spec.make()
    try:
        for i in items:
            yield runner.run(i)
    finally:
        runner.close()


# ---------------------------------------------------------------- process workers
_RUNNER: Runner | None = None


PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal the kernel sends this process when its parent dies."""
PARENT_POLL_S = 0.5
"""Where prctl is missing (not Linux), how often a worker checks that its parent lives."""


def die_with_parent(parent_pid: int) -> None:
    """End this worker when the process that started it dies, however it died: a ``kill -9``
    of the parent left its workers running (450 MB each) and writing episode files that a
    resume then raced. On Linux the kernel sends SIGKILL (``PR_SET_PDEATHSIG``); elsewhere a
    daemon thread polls the parent's pid."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    else:
        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(PARENT_POLL_S)
            os._exit(1)

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)


def _init_worker(spec: RunnerSpec, render_threads: int, parent_pid: int) -> None:
    global _RUNNER
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: one message, not N
    pin_render_threads(render_threads)
    _RUNNER = spec.make()


def _run_in_worker(item: int) -> Any:
    assert _RUNNER is not None, "worker not initialised"
    return _RUNNER.run(item)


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


def _windowed(submit: Callable[[int], Future], items: list[int], window: int,
              pending: dict[Future, int] | None = None) -> Iterator[Any]:
    """Results as they complete, at most ``window`` items in flight; ``pending`` holds
    futures (-> their item) already submitted for the items before ``items``."""
    pending = dict(pending or {})
    todo = list(items)
    while todo or pending:
        while todo and len(pending) < window:
            item = todo.pop(0)
            pending[submit(item)] = item
        done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for fut in sorted(done, key=pending.__getitem__):
            del pending[fut]
            yield fut.result()


def _run_processes(spec: RunnerSpec[R], items: list[int], workers: int) -> Iterator[R]:
    window = WINDOW_PER_WORKER * workers
    with _workers_ignore_sigint():  # the pool spawns its processes on the first submits
        pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                   initargs=(spec, (os.cpu_count() or 1) // workers, os.getpid()))

        def submit(item: int) -> Future:
            return pool.submit(_run_in_worker, item)

        first = {submit(i): i for i in items[:window]}
    with pool:
        try:
            yield from _windowed(submit, items[window:], window, first)
        except BrokenProcessPool as exc:
            raise WorkerDied(f"a worker process died ({exc}); rerun with --resume to continue") from exc
        except BaseException:  # interrupted, terminated, or the consumer failed: no orphans
            _terminate(pool)
            raise


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop every worker now (``shutdown`` alone would let them finish their items)."""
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
_RAY_RUNNER: dict[RunnerSpec, Runner] = {}


def _ray_item(spec: RunnerSpec, item: int) -> Any:
    """Body of a Ray task; Ray reuses worker processes, so the last spec's runner is kept."""
    if spec not in _RAY_RUNNER:
        for old in _RAY_RUNNER.values():
            old.close()
        _RAY_RUNNER.clear()
        pin_render_threads(1)  # one Ray CPU per task
        _RAY_RUNNER[spec] = spec.make()
    return _RAY_RUNNER[spec].run(item)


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


def _run_ray(spec: RunnerSpec[R], items: list[int], workers: int, address: str) -> Iterator[R]:
    check_ray_address(address)
    if not items:
        return
    import ray  # noqa: PLC0415
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=RAY_MAX_RETRIES)(_ray_item)
        window = max(WINDOW_PER_WORKER, WINDOW_PER_WORKER * int(ray.cluster_resources().get("CPU", workers)))
        todo = list(items)
        pending: dict = {}
        while todo or pending:
            while todo and len(pending) < window:
                i = todo.pop(0)
                pending[task.remote(spec, i)] = i
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                pending.pop(ref)
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()
