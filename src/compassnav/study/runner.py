"""Run a study's jobs: resumable, in one or several processes, failures reported, not hidden.

Each process takes the next job whose dependencies have results and whose lock no other
process holds (an ``flock`` per job: a killed process's lock is released by the kernel),
runs it and writes its result atomically. A finished job is never redone; a dependency
whose result came from another machine but whose artifact is missing here (results/ is
committed, work/ is not) is rebuilt first, deterministically. A job that raises is
recorded in ``failed/`` with its traceback in ``logs/``; the jobs that do not need it go
on, and :func:`run_study` reports the failures so the command exits non-zero.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from compassnav.data.lock import DirectoryLocked, exclusive
from compassnav.study.config import StudyConfig
from compassnav.study.jobs import artifact_ready, run_job
from compassnav.study.plan import Job, build_plan
from compassnav.study.store import StudyDir, write_json_atomic

POLL_S = 2.0
"""How often a process with nothing ready looks again (others run what it waits for)."""


@dataclass
class StudyOutcome:
    done: list[str] = field(default_factory=list)
    """Jobs this process ran."""
    failed: dict[str, str] = field(default_factory=dict)
    """Job -> the last line of its error."""
    blocked: list[str] = field(default_factory=list)
    """Jobs not run because a dependency failed."""

    @property
    def ok(self) -> bool:
        return not self.failed and not self.blocked


@contextlib.contextmanager
def _job_log(sd: StudyDir, job: Job) -> Iterator[None]:
    """Send the job's prints (trainers, progress) to its log file, not the terminal."""
    path = sd.log_path(job.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", encoding="utf-8") as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
        fh.write(f"== {job.name} started {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        yield


def _lock_target(sd: StudyDir, name: str) -> Path:
    return sd.root / "locks" / name


def _execute(job: Job, cfg: StudyConfig, sd: StudyDir, jobs: dict[str, Job], say) -> None:
    """Run ``job`` (its lock held): rebuild missing dependency artifacts, run, record."""
    for dep in job.deps:
        if not artifact_ready(sd, dep):
            with exclusive(_lock_target(sd, dep), "study job"):
                if not artifact_ready(sd, dep):
                    say(f"rebuilding {dep} (its result is here, its files are not)")
                    _execute(jobs[dep], cfg, sd, jobs, say)
    with _job_log(sd, job):
        result = run_job(job, cfg, sd)
    write_json_atomic(sd.result_path(job.name), result)
    sd.failure_path(job.name).unlink(missing_ok=True)


def run_study(cfg: StudyConfig, out: Path, *, workers: int = 1, echo=print, join: bool = False,
              helper_output: bool = True) -> StudyOutcome:
    """Run every job of ``cfg`` without a result into ``out``; ``workers`` > 1 starts that
    many processes in all (``join`` is how the extra ones enter: they read the config the
    first one recorded; ``helper_output``: they print their progress lines to this
    process's terminal)."""
    sd = StudyDir(out)
    sd.bind(cfg)
    sink = None if helper_output else subprocess.DEVNULL
    helpers = [subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", "study", "run", "--out", str(out), "--join"],
                                stdout=sink, stderr=sink)
               for _ in range(workers - 1)] if not join else []
    try:
        return _loop(cfg, sd, echo)
    finally:
        for p in helpers:
            p.wait()


def _loop(cfg: StudyConfig, sd: StudyDir, say) -> StudyOutcome:
    plan = build_plan(cfg)
    jobs = {j.name: j for j in plan}
    outcome = StudyOutcome()
    tried: set[str] = set()  # failed in this process: not retried until the next run
    while True:
        pending = [j for j in plan if not sd.has_result(j.name) and j.name not in tried]
        if not pending:
            break
        blocked = _blocked(pending, set(outcome.failed))
        ready = [j for j in pending if j.name not in blocked and all(sd.has_result(d) for d in j.deps)]
        ran = False
        for job in ready:
            try:
                with exclusive(_lock_target(sd, job.name), "study job"):
                    if sd.has_result(job.name):
                        continue
                    say(f"{job.name} ...")
                    t0 = time.perf_counter()
                    try:
                        _execute(job, cfg, sd, jobs, say)
                    except Exception as exc:  # noqa: BLE001 - recorded, reported, exit non-zero
                        _record_failure(sd, job, exc)
                        outcome.failed[job.name] = f"{type(exc).__name__}: {exc}".splitlines()[0]
                        tried.add(job.name)
                        say(f"{job.name} FAILED: {outcome.failed[job.name]} (log: {sd.log_path(job.name)})")
                    else:
                        outcome.done.append(job.name)
                        say(f"{job.name} done in {time.perf_counter() - t0:.1f} s")
                    ran = True
                    break
            except DirectoryLocked:
                continue  # another process runs it
        if ran:
            continue
        if len(blocked) == len(pending):
            outcome.blocked = blocked
            break
        time.sleep(POLL_S)  # what is left waits on jobs other processes are running
    return outcome


def _blocked(pending: list[Job], failed: set[str]) -> list[str]:
    """Pending jobs that need a failed job, directly or through other pending jobs."""
    out: set[str] = set()
    grew = True
    while grew:
        grew = False
        for j in pending:
            if j.name not in out and any(d in failed or d in out for d in j.deps):
                out.add(j.name)
                grew = True
    return [j.name for j in pending if j.name in out]


def _record_failure(sd: StudyDir, job: Job, exc: BaseException) -> None:
    buf = io.StringIO()
    traceback.print_exception(exc, file=buf)
    with sd.log_path(job.name).open("a", encoding="utf-8") as fh:
        fh.write(buf.getvalue())
    write_json_atomic(sd.failure_path(job.name), {"job": job.name, "error": f"{type(exc).__name__}: {exc}",
                                                  "at": time.strftime("%Y-%m-%d %H:%M:%S")})
