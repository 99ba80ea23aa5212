"""The worker pool shared by data generation and evaluation (:mod:`compassnav.workers.pool`):
in-process, spawned worker processes or Ray tasks, with one signal, windowing and Ray
policy. Imports nothing else of compassnav, so any layer may stand on it."""

from compassnav.workers.pool import (
    RayUnreachable,
    Runner,
    RunnerSpec,
    WorkerDied,
    check_ray_address,
    pin_render_threads,
    run_pool,
)

__all__ = [
    "RayUnreachable",
    "Runner",
    "RunnerSpec",
    "WorkerDied",
    "check_ray_address",
    "pin_render_threads",
    "run_pool",
]
