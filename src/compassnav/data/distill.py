"""The distillation episode loop: the teacher chooses, the controller executes.

It shares the GenData agent's perception and recording (APM, explored map, oracle
annotation, overlay, prompt) so SFT and RFT samples have the same input side; only
the decision comes from the teacher instead of the oracle. Success is the GenData
criterion (within the success distance of a goal view point): the paper's Stop Agent
is a separate model, so stopping is not part of what the navigation policy learns.
"""

from __future__ import annotations

import traceback
from dataclasses import fields

from compassnav.data.gendata import GenDataAgent, Trajectory, success_spl
from compassnav.data.schema import RFTSample, SFTSample
from compassnav.data.teacher import TeacherError
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.oracle import EpisodeOracle
from compassnav.reward.functions import certainty
from compassnav.sim.types import Episode

ERROR_CHARS = 2000
"""How much of a failed unit's message and traceback its stats keep (as GenData's)."""


def to_sft(sample: RFTSample, response: str, model: str) -> SFTSample:
    values = {f.name: getattr(sample, f.name) for f in fields(RFTSample)}
    return SFTSample(**values, response=response, teacher_model=model)


class DistillAgent(GenDataAgent):
    """GenData perception + a teacher's decisions."""

    def __init__(self, sim, cfg, seed, client, fields_cache=None) -> None:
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
        cfg, sim = self.cfg, self.sim
        stats = UnitStats(unit=unit, episode_id=ep.episode_id, category=ep.goal_category)
        obs = sim.reset_to(ep.scene_id, ep.start)
        oracle = EpisodeOracle(sim.navgrid, ep.goal_view_points, self.fields)
        explored = ExploredMap.for_navgrid(sim.navgrid, cfg.explored_map)
        traj = Trajectory("0", None, None)
        samples: list[SFTSample] = []
        step = 0
        while True:
            pose = sim.pose
            if self._done(oracle, pose):
                traj.success = True
                break
            if traj.steps_used >= cfg.max_primitive_steps:
                break
            decision = self._perceive(obs, pose, explored, oracle)
            if decision is None:
                break
            cands, dists = decision.candidates, decision.distances
            rft = self._sample(ep, traj, step, obs, cands, dists, decision.optimal_id, certainty(dists), None, None, unit)
            reply = self.client.ask(rft.system_prompt, rft.user_prompt, rft.image, len(cands))
            if reply is None:  # the teacher failed on this step: the episode cannot succeed
                stats.filtered["teacher_failed"] = 1
                break
            samples.append(to_sft(rft, reply.text, self.client.cfg.model))
            self._last_obs = None
            traj.record(pose, self._act(cands[reply.choice].action, traj))
            obs = self._last_obs if self._last_obs is not None else sim.observe()
            step += 1
        stats.success = traj.success
        stats.spl = success_spl(traj.success, float(ep.geodesic_distance), traj.path_length)
        stats.primitive_steps = traj.steps_used
        if traj.success:
            stats.samples = len(samples)
            stats.trajectories = 1
            return UnitResult(unit, samples, stats)
        stats.filtered["failed_root"] = 1
        return UnitResult(unit, [], stats)
