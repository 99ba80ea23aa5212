"""Compass-Data-SFT by distillation (paper §3.2): the teacher chooses on the one episode
loop, the controller executes, and :func:`distill_dataset` runs it over many episodes.

Every step is recorded with the teacher's full ``<think>...</think><answer>k</answer>``
text (and the oracle's distances, so SFT rows carry the same ground truth as RFT rows);
only steps of episodes that reach the goal become SFT samples, as in the paper.

The loop (:mod:`compassnav.rollout`) perceives exactly as for GenData (APM, explored map,
oracle annotation) and :class:`TeacherChooser` renders the same overlay and prompt as a
GenData sample, so SFT and RFT samples have the same input side; only the decision comes
from the teacher instead of the oracle. Success is the GenData criterion (within the
success distance of a goal view point: the oracle's stop): the paper's Stop Agent is a
separate model, so stopping is not part of what the navigation policy learns.

IIN: the teacher sees the composite view the paper's IIN prompt describes (the goal
image beside the overlaid observation), built by the same sample rendering as GenData's
from the episode's goal image; an episode whose goal image the filter rejects is a
counted skip, as in GenData.

Failures: a step with no reply (:class:`~compassnav.endpoint.NoReply`) ends the episode
and records the unit as *failed* (``error``), which ``--resume`` retries, and the run exits
non-zero until none is left; after :data:`MAX_CONSECUTIVE_FAILED_UNITS` in a row the run
stops. An expected skip (:class:`~compassnav.data.parallel.UnitSkipped`) is counted;
anything else, an :class:`~compassnav.endpoint.EndpointRefused` included, propagates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from compassnav.data.config import GenDataConfig, TeacherConfig
from compassnav.data.gendata import EpisodeContext, GenDataAgent, Trajectory
from compassnav.data.parallel import UnitSkipped, credited, skipped_unit
from compassnav.data.schema import RFTSample, SFTSample
from compassnav.data.teacher import TeacherClient, validate_teacher
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.decision.choice import Choice, DecisionStep, DecisionView
from compassnav.endpoint import NoReply, ResponseCache
from compassnav.reward.functions import certainty
from compassnav.sim.types import Episode

ERROR_CHARS = 2000
"""How much of a failed unit's message its stats keep."""


def to_sft(sample: RFTSample, response: str, model: str) -> SFTSample:
    values = {f.name: getattr(sample, f.name) for f in fields(RFTSample)}
    return SFTSample(**values, response=response, teacher_model=model)


class TeacherChooser:
    """Asks the teacher at every decision and keeps its answer as an SFT sample."""

    def __init__(self, agent: GenDataAgent, ctx: EpisodeContext, client: TeacherClient) -> None:
        self.agent, self.ctx, self.client = agent, ctx, client
        self.traj = Trajectory("0", None, None)
        self.samples: list[SFTSample] = []
        self.failed = False
        self.failure: str | None = None  # why the teacher gave no reply (NoReply)

    def choose(self, view: DecisionView) -> Choice | None:
        if view.optimal_id is None:  # nothing reachable: the episode cannot succeed
            return None
        rft = self.agent.sample(self.ctx, self.traj, view, certainty(view.distances))
        try:
            reply = self.client.ask(rft.system_prompt, rft.user_prompt, rft.image, len(view.candidates))
        except NoReply as exc:  # no reply at all: the unit failed (transient), not the teacher
            self.failure = str(exc)
            reply = None
        if reply is None:  # the teacher failed on this step: the episode cannot succeed
            self.failed = True
            return None
        self.samples.append(to_sft(rft, reply.text, self.client.cfg.model))
        return Choice.of(view, reply.choice, response=reply.text)

    def observed(self, step: DecisionStep) -> None:
        self.traj.record(step.pose, step.execution.moved)


class DistillAgent(GenDataAgent):
    """GenData perception and sample rendering + a teacher's decisions."""

    def __init__(self, sim, cfg, seed, client: TeacherClient, fields_cache=None) -> None:
        super().__init__(sim, cfg, seed, fields_cache)
        self.client = client

    def run_unit(self, runner, unit: int) -> UnitResult:
        """One episode. An expected skip (:class:`UnitSkipped`) is counted, like GenData's;
        everything else, an :class:`~compassnav.endpoint.EndpointRefused` (the endpoint
        refuses every request) included, propagates and stops the run."""
        try:
            ep = runner.episode(unit)
        except UnitSkipped as exc:
            return skipped_unit(unit, exc)
        return credited(self.run_teacher_episode(ep, unit), self.sim, ep)

    def run_teacher_episode(self, ep: Episode, unit: int) -> UnitResult:
        stats = UnitStats(unit=unit, episode_id=ep.episode_id, category=ep.goal_category)
        goal_rgb = goal_png = None
        if ep.task == "iin":  # the composite view: the goal image beside the observation
            goal = self.goal_image(ep, stats)
            if goal is None:  # the goal-image filter rejected it (counted in stats.filtered)
                return UnitResult(unit, [], stats)
            goal_rgb, goal_png = goal
        chooser = TeacherChooser(self, EpisodeContext(ep, unit, goal_rgb, goal_png), self.client)
        rollout = self.runner.rollout(ep, chooser).run()
        if chooser.failure is not None:
            stats.error = f"NoReply: {chooser.failure}"[-ERROR_CHARS:]
            return UnitResult(unit, [], stats)
        if chooser.failed:
            stats.filtered["teacher_failed"] = 1
        stats.success = bool(rollout.measures["success"])
        stats.spl = rollout.measures["spl"]
        stats.primitive_steps = rollout.steps_used
        if stats.success:
            stats.samples = len(chooser.samples)
            stats.trajectories = 1
            return UnitResult(unit, chooser.samples, stats)
        stats.filtered["failed_root"] = 1
        return UnitResult(unit, [], stats)


MAX_CONSECUTIVE_FAILED_UNITS = 3
"""A run stops after this many units in a row failed (the teacher is down): the rest
would only fail too, each after its full retries. ``--resume`` continues."""


def distill_dataset(
    cfg: GenDataConfig,
    tcfg: TeacherConfig,
    *,
    episodes: int,
    seed: int,
    out: str | Path,
    cache_path: str | Path,
    resume: bool = False,
    on_unit: Callable[[Any, int, int], None] | None = None,
    client: TeacherClient | None = None,
) -> dict[str, Any]:
    """Run the teacher on ``episodes`` episodes of ``cfg.task``; write SFT shards to ``out``.

    Everything that can be checked is checked before the output is touched (teacher
    options, the cache, the seed, the episodes); ``out`` is locked for the run. Units
    whose steps got no reply are recorded as failed; after
    :data:`MAX_CONSECUTIVE_FAILED_UNITS` in a row the run stops, its manifest
    ``in_progress``, for ``--resume`` to continue."""
    from compassnav.data.generate import check_run_arguments, check_units_fit_split  # noqa: PLC0415
    from compassnav.data.lock import exclusive  # noqa: PLC0415
    from compassnav.data.parallel import episodes_from_file  # noqa: PLC0415

    validate_teacher(tcfg)
    check_run_arguments(seed)
    if cfg.episodes_file:
        episodes = min(episodes, len(episodes_from_file(cfg.episodes_file)))
    else:
        check_units_fit_split(cfg, episodes)
    client = client or TeacherClient(tcfg, ResponseCache(cache_path))
    try:
        with exclusive(out, "run"):
            return _distill_locked(cfg, tcfg, client, episodes, seed, out, resume, on_unit)
    finally:
        client.close()


def _distill_locked(cfg: GenDataConfig, tcfg: TeacherConfig, client: TeacherClient, episodes: int, seed: int,
                    out: str | Path, resume: bool, on_unit: Callable[[Any, int, int], None] | None) -> dict[str, Any]:
    from compassnav.data.generate import first_scene_render_info  # noqa: PLC0415
    from compassnav.data.parallel import UnitRunner  # noqa: PLC0415
    from compassnav.data.provenance import asset_source, environment  # noqa: PLC0415
    from compassnav.data.writer import DatasetWriter  # noqa: PLC0415

    config = cfg.model_dump(mode="json")
    config["teacher"] = tcfg.model_dump(mode="json")
    writer = DatasetWriter(out, num_units=episodes, seed=seed, config=config, kind="sft",
                           units_per_shard=cfg.units_per_shard, resume=resume,
                           environment=environment(first_scene_render_info(cfg), asset_source(cfg.sim)))
    runner = UnitRunner(cfg, seed)
    agent = DistillAgent(runner.sim, cfg, seed, client, runner.fields)
    pending = writer.pending_units()
    done, streak = episodes - len(pending), 0
    try:
        for unit in pending:
            result = agent.run_unit(runner, unit)
            writer.add(result)
            done += 1
            if on_unit is not None:
                on_unit(result, done, episodes)
            streak = streak + 1 if result.stats.error else 0
            if streak >= MAX_CONSECUTIVE_FAILED_UNITS:
                writer.run["stopped"] = f"{streak} units in a row failed: {result.stats.error}"
                break
    finally:
        runner.close()
        writer.extra["teacher_counts"] = asdict(client.counters)
        writer.write_manifest()
    return writer.close(allow_missing=streak >= MAX_CONSECUTIVE_FAILED_UNITS)
