"""Teacher distillation on the one episode loop: the teacher chooses, the controller executes.

The loop (:mod:`compassnav.rollout`) perceives exactly as for GenData (APM, explored map,
oracle annotation) and :class:`TeacherChooser` renders the same overlay and prompt as a
GenData sample, so SFT and RFT samples have the same input side; only the decision comes
from the teacher instead of the oracle. Success is the GenData criterion (within the
success distance of a goal view point: the oracle's stop): the paper's Stop Agent is a
separate model, so stopping is not part of what the navigation policy learns.
"""

from __future__ import annotations

import traceback
from dataclasses import fields

from compassnav.data.gendata import EpisodeContext, GenDataAgent, Trajectory
from compassnav.data.schema import RFTSample, SFTSample
from compassnav.data.teacher import TeacherClient, TeacherError
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.decision.choice import Choice, DecisionStep, DecisionView
from compassnav.reward.functions import certainty
from compassnav.sim.types import Episode

ERROR_CHARS = 2000
"""How much of a failed unit's message and traceback its stats keep (as GenData's)."""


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

    def choose(self, view: DecisionView) -> Choice | None:
        if view.optimal_id is None:  # nothing reachable: the episode cannot succeed
            return None
        rft = self.agent.sample(self.ctx, self.traj, view, certainty(view.distances))
        reply = self.client.ask(rft.system_prompt, rft.user_prompt, rft.image, len(view.candidates))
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
        """One episode; a failure in it is a counted skip with its reason, like GenData's
        units. A :class:`TeacherError` (the endpoint refuses every request) stops the run."""
        try:
            ep = runner.episode(unit)
            return self.run_teacher_episode(ep, unit)
        except TeacherError:
            raise
        except Exception as exc:
            msg = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"
            return UnitResult(unit, [], UnitStats(unit=unit, error=msg[-ERROR_CHARS:]))

    def run_teacher_episode(self, ep: Episode, unit: int) -> UnitResult:
        stats = UnitStats(unit=unit, episode_id=ep.episode_id, category=ep.goal_category)
        chooser = TeacherChooser(self, EpisodeContext(ep, unit, None, None), self.client)
        rollout = self.runner.rollout(ep, chooser).run()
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
