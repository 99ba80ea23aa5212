"""Teacher distillation on the one episode loop: the teacher chooses, the controller executes.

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

Failures: a step with no reply (:class:`TeacherUnavailable`) ends the episode and
records the unit as *failed* (``error``), which ``--resume`` retries; an expected skip
(:class:`~compassnav.data.parallel.UnitSkipped`) is counted; anything else propagates.
"""

from __future__ import annotations

from dataclasses import fields

from compassnav.data.gendata import EpisodeContext, GenDataAgent, Trajectory
from compassnav.data.parallel import UnitSkipped, skipped_unit
from compassnav.data.schema import RFTSample, SFTSample
from compassnav.data.teacher import TeacherClient, TeacherUnavailable
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.decision.choice import Choice, DecisionStep, DecisionView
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
        self.failure: str | None = None  # why the teacher gave no reply (TeacherUnavailable)

    def choose(self, view: DecisionView) -> Choice | None:
        if view.optimal_id is None:  # nothing reachable: the episode cannot succeed
            return None
        rft = self.agent.sample(self.ctx, self.traj, view, certainty(view.distances))
        try:
            reply = self.client.ask(rft.system_prompt, rft.user_prompt, rft.image, len(view.candidates))
        except TeacherUnavailable as exc:  # no reply at all: the unit failed (transient), not the teacher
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
        everything else, a :class:`~compassnav.data.teacher.TeacherError` (the endpoint
        refuses every request) included, propagates and stops the run."""
        try:
            ep = runner.episode(unit)
        except UnitSkipped as exc:
            return skipped_unit(unit, exc)
        return self.run_teacher_episode(ep, unit)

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
            stats.error = f"TeacherUnavailable: {chooser.failure}"[-ERROR_CHARS:]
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
