"""The one worker pool data generation and evaluation share (compassnav.workers): the same
results in every mode, workers that ignore Ctrl-C and render with their share of threads,
a dead worker reported as WorkerDied, no orphans when the consumer stops, and a Ray
address probed in seconds (also by ``run_eval``, before the run directory exists)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from compassnav.workers import RayUnreachable, RunnerSpec, WorkerDied, check_ray_address, run_pool
from compassnav.workers.pool import RENDER_THREADS_ENV

DIE_AT = 3


class Probe:
    """A runner that reports what its worker process looks like, with the item squared."""

    def __init__(self, offset: int) -> None:
        self.offset = offset

    def run(self, item: int) -> tuple[int, int, bool, str | None, int]:
        if item == DIE_AT and self.offset < 0:
            os._exit(3)  # a crashed worker (a renderer segfault, the OOM killer)
        sigint_ignored = signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        return item, item * item + self.offset, sigint_ignored, os.environ.get(RENDER_THREADS_ENV), os.getpid()

    def close(self) -> None:
        pass


def probe(offset: int) -> Probe:
    return Probe(offset)


def test_processes_give_the_in_process_results_and_shield_their_workers() -> None:
    items = list(range(7))
    spec = RunnerSpec(probe, (10,))
    alone = list(run_pool(spec, items, workers=1))
    pooled = list(run_pool(spec, items, workers=2))
    assert [r[:2] for r in alone] == [(i, i * i + 10) for i in items]
    assert sorted(r[:2] for r in pooled) == [r[:2] for r in alone]
    assert {r[4] for r in alone} == {os.getpid()}
    workers = {r[4] for r in pooled}
    assert 1 <= len(workers) <= 2 and os.getpid() not in workers  # the executor spawns on demand
    assert all(r[2] for r in pooled)  # Ctrl-C is the parent's: every worker ignores SIGINT
    threads = os.environ.get(RENDER_THREADS_ENV) or str(max(1, (os.cpu_count() or 1) // 2))
    assert {r[3] for r in pooled} == {threads}


def test_a_dead_worker_is_reported_as_worker_died() -> None:
    with pytest.raises(WorkerDied, match="rerun with --resume"):
        list(run_pool(RunnerSpec(probe, (-1,)), list(range(6)), workers=2))


def test_a_consumer_that_stops_leaves_no_worker_behind() -> None:
    stream = run_pool(RunnerSpec(probe, (0,)), list(range(8)), workers=2)
    first = next(stream)
    stream.close()  # what an exception in the consumer's loop does to the generator
    for _ in range(50):
        try:
            os.kill(first[4], 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"worker {first[4]} still alive after the consumer stopped")


def test_bad_arguments_and_an_unreachable_ray_cluster_fail_fast(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers must be >= 1"):
        list(run_pool(RunnerSpec(probe, (0,)), [1], workers=0))
    pytest.importorskip("ray")
    t0 = time.monotonic()
    with pytest.raises(RayUnreachable, match="cannot reach the Ray cluster"):
        check_ray_address("127.0.0.1:1")
    assert time.monotonic() - t0 < 5.0

    from compassnav.config import load_config  # noqa: PLC0415
    from compassnav.eval.config import EvalConfig  # noqa: PLC0415
    from compassnav.eval.run import run_eval  # noqa: PLC0415

    out = tmp_path / "never"
    with pytest.raises(RayUnreachable):
        run_eval(load_config(EvalConfig, None, []), 2, out, ray_address="127.0.0.1:1", progress=False)
    assert not out.exists()


def test_the_pool_stands_on_nothing_of_compassnav_and_both_users_stand_on_it() -> None:
    """Any layer may import the pool: it imports no other compassnav module, and data
    generation and evaluation have no pool of their own."""
    import ast  # noqa: PLC0415

    import compassnav  # noqa: PLC0415

    pkg = Path(compassnav.__file__).parent

    def imports(path: Path) -> set[str]:
        tree = ast.parse(path.read_text())
        return ({n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
                | {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names})

    for path in sorted((pkg / "workers").glob("*.py")):
        assert {m for m in imports(path) if m.startswith("compassnav") and not m.startswith("compassnav.workers")} == set()
    for user in ("data/parallel.py", "eval/run.py"):
        mods = imports(pkg / user)
        assert "compassnav.workers" in mods and not mods & {"multiprocessing", "concurrent.futures", "ray"}, user
