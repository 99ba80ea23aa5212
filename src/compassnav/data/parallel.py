"""Generation units as jobs of the shared worker pool (:mod:`compassnav.workers`).

A unit (episode index) is a pure function of (config, seed, unit), so in-process, worker
processes and Ray tasks produce the same results; the writer puts them in unit order.
Each worker builds one :class:`UnitRunner` (its own simulator) and reuses it, so houses
and distance fields stay cached per worker; the pool owns spawning, signals, windowing
and the Ray probe. Only a declared, deterministic reason to skip a unit
(:class:`UnitSkipped`: the scene has no episode to sample, an episode lacks what its task
needs) becomes a counted skip with its reason in the manifest; any other exception is a
bug or an environment failure and propagates, so it is never hidden among the skips. A
worker process that dies raises :class:`~compassnav.workers.WorkerDied`; an interrupted
run (Ctrl-C, SIGTERM, an error) terminates its workers before it exits. Either way a ``--resume``
rerun continues from the last written shard.
"""

from __future__ import annotations

from collections.abc import Iterator

from compassnav.data.config import GenDataConfig
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.sim.config import SimConfig
from compassnav.sim.episode_files import (
    EpisodeFileError,
    adopt_episode,
    episodes_for_backend,
    load_episodes,
)
from compassnav.sim.episodes import sample_iin_episodes, sample_objectnav_episodes
from compassnav.sim.types import Episode
from compassnav.workers import RayUnreachable, RunnerSpec, WorkerDied, check_ray_address, run_pool

__all__ = [
    "RayUnreachable",
    "UnitRunner",
    "UnitSkipped",
    "WorkerDied",
    "check_ray_address",
    "credited",
    "episodes_from_file",
    "run_units",
    "skipped_unit",
]


class UnitSkipped(Exception):
    """The declared family of expected skips: a unit that deterministically cannot run
    (rerunning gives the same answer), counted in the manifest instead of failing the run."""


def episodes_from_file(path: str, sim: SimConfig | None = None) -> list[Episode]:
    """The episodes of ``episodes_file`` (scenes named as ``sim``'s backend names them);
    every problem is one :class:`EpisodeFileError` naming the file (an empty list included:
    every unit would fail)."""
    episodes = load_episodes(path)
    if not episodes:
        raise EpisodeFileError(f"episode file {path!r} holds no episodes")
    if sim is None:
        return episodes
    try:
        return episodes_for_backend(episodes, sim)
    except ValueError as exc:
        raise EpisodeFileError(f"episode file {path!r}: {exc}") from None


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
                self._episodes_file = episodes_from_file(cfg.episodes_file, cfg.sim)
            ep = self._episodes_file[unit]
            try:
                ep = adopt_episode(self.sim, ep)
            except ValueError as exc:  # a start off this backend's floor: the unit cannot run, rerun or not
                raise UnitSkipped(str(exc)) from None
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
        return credited(self.agent.run_episode(ep, unit), self.sim, ep)

    def close(self) -> None:
        self.sim.close()


def credited(result: UnitResult, sim, ep: Episode) -> UnitResult:
    """``result`` with the catalog models of ``ep``'s scene (from the house ``sim`` built
    for it: :func:`~compassnav.sim.assets.credits.scene_models`), for the dataset's credits."""
    from compassnav.sim.assets.credits import scene_models  # noqa: PLC0415

    result.models = scene_models(sim, ep.scene_id)
    return result


def skipped_unit(unit: int, exc: UnitSkipped) -> UnitResult:
    """The result of an expected skip: no samples, the reason kept and counted."""
    return UnitResult(unit, [], UnitStats(unit=unit, skipped=str(exc), filtered={"unit_skipped": 1}))


def _unit_runner(cfg_json: str, seed: int) -> UnitRunner:
    """A worker's runner (module level, so a :class:`RunnerSpec` naming it pickles)."""
    return UnitRunner(GenDataConfig.model_validate_json(cfg_json), seed)


def run_units(
    cfg: GenDataConfig,
    seed: int,
    units: list[int],
    workers: int = 1,
    ray_address: str | None = None,
) -> Iterator[UnitResult]:
    """Yield one result per unit (completion order) from :func:`compassnav.workers.run_pool`.
    ``ray_address`` "local" starts a local Ray with ``workers`` CPUs; any other value is
    passed to ``ray.init``."""
    yield from run_pool(RunnerSpec(_unit_runner, (cfg.model_dump_json(), int(seed))), units, workers, ray_address)
