"""The GenData agent (paper §3.1, App. C.2): oracle-greedy navigation with dense
annotation and backtracking, on the one episode loop (:mod:`compassnav.rollout`).

The loop perceives (explored map, APM, oracle distance of every candidate), asks its
chooser and executes. GenData's chooser is a :class:`Recorder` around the decision layer's
oracle-greedy policy (:class:`~compassnav.decision.greedy.GreedyPolicy`, configured by
``greedy:``, the same rule ``compassnav decide`` runs): it records a sample at every
decision the policy takes with one of the offered arrows (an escape move records none: its
image would show arrows the agent did not take), and where the decision is ambiguous
(certainty g_t below the threshold, or several candidates within a tolerance of the best)
it records the state (pose, explored-map copy, candidates, policy history) as a
:class:`BranchPoint`. After the trajectory the agent returns to the most ambiguous
recorded states, takes the best *alternative* and continues greedily: a new trajectory
sharing the prefix, recorded from the branch point on, that ends as soon as it rejoins a
state already recorded (its samples would repeat ones already written). Everything is a
pure function of (config, seed, unit), which is what makes resume and parallel generation
reproduce the same dataset.

Beside them it records the Stop Agent's question (``stop_samples:``,
:mod:`compassnav.data.stop_samples`) at every new state a trajectory decides at and where it
ends by the oracle's stop: the Navigator's stop input on the raw frame, labelled by the
oracle stop. The loop's automatic stop ends a trajectory as soon as it is within the
success distance, so the decisions are negatives and a trajectory's end is the only state
that can be positive; the negatives are subsampled per unit to the configured ratio.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from PIL import Image

from compassnav.data import GENERATOR_VERSION
from compassnav.data.ambiguity import is_ambiguous
from compassnav.data.config import GenDataConfig
from compassnav.data.filters import GoalImageFilter, loop_check
from compassnav.data.schema import CandidateRecord, Provenance, RFTSample
from compassnav.data.stop_samples import StopSample, balance, oracle_label
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.decision.actions import Candidate
from compassnav.decision.choice import Choice, DecisionStep, DecisionView
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.goal_view import episode_goal_photo
from compassnav.decision.greedy import GreedyPolicy, PolicyState
from compassnav.decision.model_input import model_input, stop_model_input
from compassnav.decision.oracle import EpisodeOracle
from compassnav.prompts.answers import STOP_ANSWER
from compassnav.reward.functions import certainty
from compassnav.rollout.oracle_agent import greedy_policy
from compassnav.rollout.runner import EpisodeRunner, Outcome, Start
from compassnav.sim.framememo import FrameMemo
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Observation, Pose

POSE_KEY_DECIMALS = 4
"""A state is identified by its pose rounded to 0.1 mm / 1e-4 rad: grid kinematics reproduce
poses bit for bit, so a rejoining branch meets exactly the recorded pose."""


def encode_image(rgb: np.ndarray, cfg: GenDataConfig) -> bytes:
    """The sample image's bytes: PNG through Pillow, JPEG through OpenCV.

    OpenCV's encoder is the same libjpeg(-turbo) with the same defaults as Pillow's (baseline,
    4:2:0, the same quality tables): here it writes the very bytes Pillow writes (the pinned
    shard digests of ``tests/test_data_provenance.py`` check it), ~25% faster at 1920x1080
    because the frame is not copied into a Pillow image first."""
    arr = np.ascontiguousarray(rgb, dtype=np.uint8)
    if cfg.image_format == "png":
        buf = io.BytesIO()
        Image.fromarray(arr).save(buf, format="PNG", compress_level=cfg.png_compress_level)
        return buf.getvalue()
    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(arr, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, cfg.jpeg_quality])
    if not ok:
        raise RuntimeError(f"OpenCV could not encode a {arr.shape} image as JPEG")
    return jpeg.tobytes()


def best_alternative(distances: list[float | None], best: int) -> int | None:
    """The nearest reachable candidate other than ``best`` (ties: lower id)."""
    options = [(d, i) for i, d in enumerate(distances) if d is not None and i != best]
    return min(options)[1] if options else None


def pose_key(pose: Pose) -> tuple[float, float, float]:
    return (round(pose.x, POSE_KEY_DECIMALS), round(pose.y, POSE_KEY_DECIMALS), round(pose.yaw, POSE_KEY_DECIMALS))


@dataclass
class BranchPoint:
    """A recorded ambiguous state to come back to."""

    branch: str  # the trajectory it was recorded on
    step: int
    pose: Pose
    explored: ExploredMap
    candidates: list[Candidate]
    certainty: float
    reached: list[float | None]
    executed: int
    steps_used: int
    depth: int
    policy: PolicyState  # the greedy policy's history at this point (visits, stall count)


@dataclass
class Trajectory:
    branch: str
    parent: str | None
    branch_step: int | None
    samples: list[RFTSample] = field(default_factory=list)
    # one entry each per decision executed (sampled or escape): where it was taken, metres
    # its action travelled; written together by ``record`` (the loop filter reads both)
    positions: list[tuple[float, float]] = field(default_factory=list)
    moved: list[float] = field(default_factory=list)
    success: bool = False
    escapes: int = 0  # decisions that executed the policy's escape move (no sample recorded)
    single_choice: int = 0  # single-choice samples (only the turn-around offered) recorded
    rejoined: str | None = None  # the trajectory whose recorded state this branch ran into
    # stop samples, their image not yet rendered: only the ones balancing keeps are (rendered
    # again at their pose: same scene and pose, same pixels), so no unit holds all its frames
    stops: list[StopSample] = field(default_factory=list)

    def record(self, pose: Pose, moved: float) -> None:
        """One executed decision: the position it was taken at and the metres it moved."""
        self.positions.append((pose.x, pose.y))
        self.moved.append(float(moved))


@dataclass
class EpisodeContext:
    """What every trajectory of one episode shares."""

    episode: Episode
    unit: int
    goal_rgb: np.ndarray | None
    goal_png: bytes | None
    oracle: EpisodeOracle | None = None
    stop_states: set[tuple[float, float, float]] = field(default_factory=set)  # states with a stop sample
    recorded: dict[tuple[float, float, float], Trajectory] = field(default_factory=dict)  # state -> owner
    counts: dict[str, int] = field(default_factory=dict)  # samples not recorded, by reason

    def skip(self, reason: str) -> None:
        self.counts[reason] = self.counts.get(reason, 0) + 1


class Recorder:
    """GenData's chooser: the greedy policy's choice, recorded as samples and branch points.

    ``forced`` is a branch's first decision (the alternative taken at its branch point);
    ``points`` receives ambiguous states (``None``: this trajectory may not branch further).
    """

    def __init__(self, agent: GenDataAgent, ctx: EpisodeContext, traj: Trajectory, policy: GreedyPolicy,
                 points: list[BranchPoint] | None, depth: int, forced: Choice | None = None) -> None:
        self.agent, self.ctx, self.traj, self.policy = agent, ctx, traj, policy
        self.points, self.depth, self.forced = points, depth, forced

    def choose(self, view: DecisionView) -> Choice | None:
        if self.forced is not None:
            choice, self.forced = self.forced, None
            return choice
        if view.optimal_id is None:  # nothing reachable: the episode cannot continue
            return None
        key = pose_key(view.pose)
        owner = self.ctx.recorded.get(key)
        if owner is not None and owner is not self.traj:  # a branch rejoined a recorded state
            self.traj.rejoined = owner.branch
            return None
        self.agent.record_stop(self.ctx, self.traj, view.step, view.observation)
        choice = self.policy.choose(view)
        if not choice.escape:
            if owner is not None:  # this trajectory looped back to its own state
                self.ctx.skip("duplicate_state")
            else:
                self._record(view, choice, key)
        return choice

    def _record(self, view: DecisionView, choice: Choice, key: tuple[float, float, float]) -> None:
        cfg = self.agent.cfg
        g = certainty(view.distances)
        single = len(view.candidates) == 1
        cap = cfg.max_single_choice_samples
        if single and cap is not None and self.traj.single_choice >= cap:
            self.ctx.skip("single_choice_cap")
        else:
            self.traj.single_choice += int(single)
            self.traj.samples.append(self.agent.sample(self.ctx, self.traj, view, g))
            self.ctx.recorded[key] = self.traj
            self.agent.frames.keep(view.observation)  # a branch that rejoins here perceives it again
        bt = cfg.backtracking
        assert choice.reached is not None
        if (self.points is not None and is_ambiguous(view.distances, g, bt.certainty_threshold, bt.distance_tolerance)
                and best_alternative(choice.reached, choice.candidate_id) is not None):
            self.points.append(BranchPoint(
                self.traj.branch, view.step, view.pose, replace(view.explored, explored=view.explored.explored.copy()),
                view.candidates, g, choice.reached, choice.candidate_id, view.steps_used, self.depth,
                self.policy.snapshot(),
            ))
            self.agent.frames.keep(view.observation)  # the branch starts on this frame

    def observed(self, step: DecisionStep) -> None:
        self.traj.escapes += int(step.choice.escape)
        self.traj.record(step.pose, step.execution.moved)
        self.policy.observed(step)


class GenDataAgent:
    """Runs one episode (one unit) on a simulator and returns its samples and counts."""

    def __init__(self, sim: Simulator, cfg: GenDataConfig, seed: int, fields: DistanceFieldCache | None = None) -> None:
        # the frames of branch points and recorded states, kept for the unit: a branch starts
        # on (and may rejoin) a state whose frame was rendered already (same scene and pose,
        # same pixels: not rendered again)
        self.frames = FrameMemo(sim)
        self.sim = self.frames
        self.cfg = cfg
        self.seed = int(seed)
        self.runner = EpisodeRunner(self.frames, cfg.rollout, fields)
        self.goal_filter = GoalImageFilter(cfg.filters)

    @property
    def fields(self) -> DistanceFieldCache:
        return self.runner.fields

    def sample(self, ctx: EpisodeContext, traj: Trajectory, view: DecisionView, g: float) -> RFTSample:
        """The RFT sample of one decision (the paper's data contract): the model input is
        :func:`~compassnav.decision.model_input.model_input`'s, the Navigator's builder."""
        ep, obs = ctx.episode, view.observation
        shown = model_input(obs.rgb, view.candidates, self.sim.camera, ep.task, ep.goal_category, ctx.goal_rgb)
        prompt = shown.prompt
        return RFTSample(
            sample_id=f"{ep.episode_id}/{traj.branch}/{view.step:03d}",
            episode_id=ep.episode_id,
            scene_id=ep.scene_id,
            step=view.step,
            task=ep.task,
            goal=ep.goal_category,
            image=encode_image(shown.image, self.cfg),
            goal_image=ctx.goal_png,
            candidates=[
                CandidateRecord(c.id, c.r, c.theta, (float(c.landing[0]), float(c.landing[1])), c.explored, d)
                for c, d in zip(view.candidates, view.distances, strict=True)
            ],
            optimal_id=int(view.optimal_id),  # type: ignore[arg-type]  # the recorder skips None
            certainty=float(g),
            system_prompt=prompt.system,
            user_prompt=prompt.user,
            prompt_version=prompt.version,
            provenance=Provenance(traj.branch, traj.parent, traj.branch_step, GENERATOR_VERSION, self.seed, ctx.unit),
            pose=(obs.pose.x, obs.pose.y, obs.pose.yaw),
        )

    def record_stop(self, ctx: EpisodeContext, traj: Trajectory, step: int, obs: Observation) -> None:
        """The Stop Agent's question at a new state (:func:`stop_model_input`, the Navigator's
        builder) with the oracle stop's label; nothing when disabled or already recorded."""
        key = pose_key(obs.pose)
        if not self.cfg.stop_samples.enabled or key in ctx.stop_states:
            return
        assert ctx.oracle is not None
        ctx.stop_states.add(key)
        ep = ctx.episode
        prompt = stop_model_input(obs.rgb, ep.task, ep.goal_category, ctx.goal_rgb).prompt
        dist = float(ctx.oracle.goal_distance(obs.pose))
        label = oracle_label(dist, self.sim.success_distance, lambda: obs.instance, tuple(ep.goal_object_ids),
                             self.cfg.stop_samples.min_goal_pixels)  # evaluation's oracle stop rule
        # a positive is always kept (``balance``), so its view is encoded now rather than
        # rendered again at the end of the unit; a negative waits for the draw that keeps it
        image = self._stop_bytes(ctx, obs.rgb) if label == STOP_ANSWER else b""
        sample = StopSample(
            sample_id=f"{ep.episode_id}/{traj.branch}/{step:03d}", episode_id=ep.episode_id, scene_id=ep.scene_id,
            step=step, task=ep.task, goal=ep.goal_category, image=image, label=label, goal_distance=dist,
            system_prompt=prompt.system, user_prompt=prompt.user, prompt_version=prompt.version,
            provenance=Provenance(traj.branch, traj.parent, traj.branch_step, GENERATOR_VERSION, self.seed, ctx.unit),
            pose=(obs.pose.x, obs.pose.y, obs.pose.yaw), goal_image=ctx.goal_png,
        )
        traj.stops.append(sample)

    def stop_image(self, ctx: EpisodeContext, s: StopSample) -> bytes:
        """The encoded view of a kept stop sample: the one encoded when it was recorded, else
        its state's frame rendered again (or taken from the frame memo)."""
        if s.image:
            return s.image
        return self._stop_bytes(ctx, self.sim.reset_to(ctx.episode.scene_id, Pose(*s.pose)).rgb)

    def _stop_bytes(self, ctx: EpisodeContext, rgb: np.ndarray) -> bytes:
        """The Stop Agent's view of ``rgb`` as the Navigator asks it (:func:`stop_model_input`), encoded."""
        ep = ctx.episode
        return encode_image(stop_model_input(rgb, ep.task, ep.goal_category, ctx.goal_rgb).image, self.cfg)

    def record_end(self, ctx: EpisodeContext, traj: Trajectory, rollout) -> None:
        """Where a trajectory ended by the oracle's stop: the state the Stop Agent should stop at."""
        if self.cfg.stop_samples.enabled and rollout.outcome is Outcome.STOPPED:
            obs = self.sim.reset_to(ctx.episode.scene_id, rollout.pose)
            self.record_stop(ctx, traj, rollout.start.step + rollout.decisions, obs)

    def goal_image(self, ep: Episode, stats: UnitStats) -> tuple[np.ndarray, bytes] | None:
        """IIN: the goal image rendered from the episode's goal view (None if filtered out)."""
        if ep.goal_image_pose is None:
            raise ValueError(f"IIN episode {ep.episode_id} has no goal_image_pose")
        self.sim.load_scene(ep.scene_id)
        gobs = episode_goal_photo(self.sim, ep, self.cfg.sim.episodes)
        verdict = self.goal_filter.check(gobs.rgb, gobs.instance, ep.goal_object_ids, ep.goal_category)
        if not verdict.keep:
            stats.filtered[verdict.reason or "goal_image"] = 1
            return None
        return gobs.rgb, encode_image(gobs.rgb, self.cfg)

    # ------------------------------------------------------------------ one episode
    def run_episode(self, ep: Episode, unit: int) -> UnitResult:
        self.frames.clear()
        try:
            return self._run_episode(ep, unit)
        finally:
            self.frames.clear()  # a unit's frames are of no use to the next one

    def _run_episode(self, ep: Episode, unit: int) -> UnitResult:
        cfg, runner = self.cfg, self.runner
        stats = UnitStats(unit=unit, episode_id=ep.episode_id, category=ep.goal_category)
        goal_rgb = goal_png = None
        if ep.task == "iin":
            goal = self.goal_image(ep, stats)
            if goal is None:
                return UnitResult(unit, [], stats)
            goal_rgb, goal_png = goal
        oracle = runner.oracle(ep)
        ctx = EpisodeContext(ep, unit, goal_rgb, goal_png, oracle)
        points: list[BranchPoint] = []
        root = Trajectory("0", None, None)
        rec = Recorder(self, ctx, root, greedy_policy(runner, oracle, cfg.greedy), points, depth=1)
        rollout = runner.rollout(ep, rec, oracle).run()
        self.record_end(ctx, root, rollout)
        root.success = bool(rollout.measures["success"])
        stats.success = root.success
        stats.spl = rollout.measures["spl"]
        stats.primitive_steps = rollout.steps_used
        trajectories = [root]
        taken: set[tuple[str, int]] = set()
        while cfg.backtracking.enabled and stats.branches_run < cfg.backtracking.max_branches_per_episode:
            open_points = [p for p in points if (p.branch, p.step) not in taken]
            if not open_points:
                break
            bp = min(open_points, key=lambda p: (p.depth, p.certainty, p.branch, p.step))
            taken.add((bp.branch, bp.step))
            alt = best_alternative(bp.reached, bp.executed)
            if alt is None:
                continue
            traj = self._branch(ctx, oracle, bp, alt, points, trajectories)
            stats.branches_run += 1
            stats.branches_succeeded += traj.success
            trajectories.append(traj)
        return self._collect(trajectories, ctx, stats)

    def _branch(self, ctx: EpisodeContext, oracle, bp: BranchPoint, alt: int, points: list[BranchPoint],
                trajectories: list[Trajectory]) -> Trajectory:
        """Return to ``bp``, take the alternative ``alt`` and continue greedily."""
        cfg = self.cfg
        traj = Trajectory(f"{bp.branch}.{bp.step}", bp.branch, bp.step)
        policy = greedy_policy(self.runner, oracle, cfg.greedy)
        policy.state = replace(bp.policy, visited=list(bp.policy.visited), last=alt)  # it took the alternative here
        sub = points if bp.depth + 1 <= cfg.backtracking.max_depth else None
        forced = Choice(alt, bp.candidates[alt].action)
        rec = Recorder(self, ctx, traj, policy, sub, bp.depth + 1, forced)
        rollout = self.runner.rollout(ctx.episode, rec, oracle, Start(bp.pose, bp.explored, bp.step, bp.steps_used)).run()
        self.record_end(ctx, traj, rollout)
        if rollout.outcome is Outcome.GAVE_UP and traj.rejoined is not None:
            owner = next(t for t in trajectories if t.branch == traj.rejoined)
            traj.success = owner.success  # from the rejoined state on it is that trajectory
            ctx.skip("rejoined_branch")
        else:
            traj.success = bool(rollout.measures["success"])
        return traj

    def _collect(self, trajectories: list[Trajectory], ctx: EpisodeContext, stats: UnitStats) -> UnitResult:
        """Keep the samples of successful trajectories that pass the loop filter."""
        cfg = self.cfg
        stats.filtered.update(ctx.counts)
        escapes = sum(t.escapes for t in trajectories)  # decisions without a sample, all trajectories run
        if escapes:
            stats.filtered["escape_decision"] = escapes
        samples: list[RFTSample] = []
        stops: list[StopSample] = []
        for traj in trajectories:
            if not traj.success and not cfg.keep_failed:
                key = "failed_root" if traj.branch == "0" else "failed_branch"
                stats.filtered[key] = stats.filtered.get(key, 0) + 1
                continue
            verdict = loop_check(np.array(traj.positions), np.array(traj.moved), cfg.filters)
            if not verdict.keep:
                stats.filtered[verdict.reason or "loop"] = stats.filtered.get(verdict.reason or "loop", 0) + 1
                continue
            samples.extend(traj.samples)
            stops.extend(traj.stops)
            stats.trajectories += 1
        stats.samples = len(samples)
        kept = balance(stops, cfg.stop_samples.negatives_per_positive, self.seed, ctx.unit)
        stats.stop_positives, stats.stop_negatives = kept.positives, kept.negatives
        stats.stop_dropped_negatives = kept.dropped_negatives
        stop_samples = [replace(s, image=self.stop_image(ctx, s)) for s in kept.samples]
        return UnitResult(ctx.unit, samples, stats, stop_samples)
