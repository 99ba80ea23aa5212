"""The GenData agent (paper §3.1, App. C.2): oracle-greedy navigation with dense
annotation and backtracking.

Each step: observe, update the explored map, propose candidates (APM), annotate every
candidate's geodesic distance (oracle), record a sample, execute the nearest-to-goal
candidate with the turn-then-move controller (at a dead end the policy's escape move
instead, and then no sample: see ``GenDataAgent._run``). A trajectory ends within the success
distance of a goal view point (min of geodesic and Euclidean, as the authors' code) or
after the primitive-step cap. Where the decision is ambiguous (certainty g_t below the
threshold, or several candidates within a tolerance of the best) the state (pose,
explored-map copy, candidates) is recorded; after the trajectory the agent returns to
the most ambiguous recorded states (``sim.reset_to``), takes the best *alternative*, and
continues greedily to the goal: a new trajectory sharing the prefix, recorded from the
branch point on. The step choice itself is the decision layer's oracle-greedy policy
(:class:`~compassnav.decision.greedy.GreedyPolicy`, configured by ``greedy:``), the same
one ``compassnav decide`` runs; this module adds recording and backtracking. Everything
is a pure function of (config, seed, unit), which is what makes resume and parallel
generation reproduce the same dataset.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field, replace

import numpy as np
from PIL import Image

from compassnav.data import GENERATOR_VERSION
from compassnav.data.ambiguity import is_ambiguous
from compassnav.data.config import GenDataConfig
from compassnav.data.filters import GoalImageFilter, loop_check
from compassnav.data.prompts import render_prompt
from compassnav.data.schema import CandidateRecord, Provenance, RFTSample
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.decision.actions import Candidate, PolarAction
from compassnav.decision.apm import propose
from compassnav.decision.controller import execute, translate
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.greedy import (
    GreedyPolicy,
    PolicyState,
    goal_distance,
    sim_kinematics,
    sim_success_distance,
)
from compassnav.decision.oracle import EpisodeOracle, optimal_id
from compassnav.decision.overlay import compose_iin, draw_candidates
from compassnav.reward.functions import certainty
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Observation, Pose


def encode_image(rgb: np.ndarray, cfg: GenDataConfig) -> bytes:
    buf = io.BytesIO()
    img = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8))
    if cfg.image_format == "png":
        img.save(buf, format="PNG", compress_level=cfg.png_compress_level)
    else:
        img.save(buf, format="JPEG", quality=cfg.jpeg_quality)
    return buf.getvalue()


def best_alternative(distances: list[float | None], best: int) -> int | None:
    """The nearest reachable candidate other than ``best`` (ties: lower id)."""
    options = [(d, i) for i, d in enumerate(distances) if d is not None and i != best]
    return min(options)[1] if options else None


@dataclass
class Decision:
    """One annotated decision point: the candidates offered, their distances, the argmin."""

    candidates: list[Candidate]
    distances: list[float | None]
    optimal_id: int


@dataclass
class BranchPoint:
    """A recorded ambiguous state to come back to."""

    branch: str  # the trajectory it was recorded on
    step: int
    pose: Pose
    explored: ExploredMap
    candidates: list[Candidate]
    distances: list[float | None]
    certainty: float
    reached: list[float | None]
    executed: int
    steps_used: int
    path_length: float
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
    steps_used: int = 0
    path_length: float = 0.0
    escapes: int = 0  # decisions that executed the policy's escape move (no sample recorded)

    def record(self, pose: Pose, moved: float) -> None:
        """One executed decision: the position it was taken at and the metres it moved."""
        self.positions.append((pose.x, pose.y))
        self.moved.append(float(moved))


class GenDataAgent:
    """Runs one episode (one unit) on a simulator and returns its samples and counts."""

    def __init__(self, sim: Simulator, cfg: GenDataConfig, seed: int, fields: DistanceFieldCache | None = None) -> None:
        self.sim = sim
        self.cfg = cfg
        self.seed = int(seed)
        self.fields = fields if fields is not None else DistanceFieldCache()  # an empty cache is falsy
        self.goal_filter = GoalImageFilter(cfg.filters)
        self._last_obs: Observation | None = None
        self.escapes = 0  # escape decisions over this agent's lifetime (measurement)
        self.escape_steps = 0  # primitive steps those took

    # ------------------------------------------------------------------ helpers
    def _done(self, oracle: EpisodeOracle, pose: Pose) -> bool:
        return goal_distance(oracle, pose) < sim_success_distance(self.sim)

    def _perceive(self, obs: Observation, pose: Pose, explored: ExploredMap, oracle: EpisodeOracle) -> Decision | None:
        """Where every decision point starts (GenData and teacher distillation alike): update
        the explored map with the frame, propose candidates (APM) and annotate each with its
        geodesic distance (oracle). ``None`` when no candidate is reachable."""
        sim = self.sim
        explored.update(obs.depth, sim.intrinsics, sim.camera_height, pose)
        cands = propose(obs.depth, sim.intrinsics, sim.camera_height, pose, explored, self.cfg.apm)
        dists = oracle.annotate(cands, pose)
        best = optimal_id(cands, dists)
        return None if best is None else Decision(cands, dists, best)

    def _policy(self, oracle: EpisodeOracle, state: PolicyState | None = None) -> GreedyPolicy:
        return GreedyPolicy(self.cfg.greedy, self._kinematics(), oracle.distance, self.cfg.apm.r_min, state)

    def _image(self, obs: Observation, cands: list[Candidate], goal_rgb: np.ndarray | None) -> bytes:
        img = draw_candidates(obs.rgb, cands, self.sim.intrinsics, self.sim.camera_height)
        if goal_rgb is not None:
            img = compose_iin(img, goal_rgb)
        return encode_image(img, self.cfg)

    def _sample(
        self, ep: Episode, traj: Trajectory, step: int, obs: Observation, cands: list[Candidate],
        dists: list[float | None], best: int, g: float, goal_rgb: np.ndarray | None, goal_png: bytes | None, unit: int,
    ) -> RFTSample:
        prompt = render_prompt(ep.task, ep.goal_category, len(cands))
        return RFTSample(
            sample_id=f"{ep.episode_id}/{traj.branch}/{step:03d}",
            episode_id=ep.episode_id,
            scene_id=ep.scene_id,
            step=step,
            task=ep.task,
            goal=ep.goal_category,
            image=self._image(obs, cands, goal_rgb),
            goal_image=goal_png,
            candidates=[
                CandidateRecord(c.id, c.r, c.theta, (float(c.landing[0]), float(c.landing[1])), c.explored, d)
                for c, d in zip(cands, dists, strict=True)
            ],
            optimal_id=best,
            certainty=float(g),
            system_prompt=prompt.system,
            user_prompt=prompt.user,
            prompt_version=prompt.version,
            provenance=Provenance(traj.branch, traj.parent, traj.branch_step, GENERATOR_VERSION, self.seed, unit),
            pose=(obs.pose.x, obs.pose.y, obs.pose.yaw),
        )

    # ------------------------------------------------------------------ one trajectory
    def _run(
        self, ep: Episode, oracle: EpisodeOracle, traj: Trajectory, pose: Pose, explored: ExploredMap,
        first_step: int, points: list[BranchPoint], depth: int, goal: tuple[np.ndarray | None, bytes | None], unit: int,
        policy: GreedyPolicy,
    ) -> None:
        """Follow ``policy`` from ``pose`` until success or the step cap, recording samples
        and ambiguous points (only while ``depth`` allows further branching).

        A decision where the policy escapes (``Choice.escape``: a move that is none of the
        arrows) records no sample: the image would show arrows the agent did not take and
        the label would name one it did not execute. The escape still spends primitive
        steps and counts in the manifest (``filtered.escape_decision``)."""
        cfg = self.cfg
        sim = self.sim
        last = self._last_obs
        same = last is not None and last.pose == pose and sim.pose == pose and sim.scene_id == ep.scene_id
        obs = last if same else sim.reset_to(ep.scene_id, pose)
        step = first_step
        while True:
            pose = sim.pose
            if self._done(oracle, pose):
                traj.success = True
                return
            if traj.steps_used >= cfg.max_primitive_steps:
                return
            decision = self._perceive(obs, pose, explored, oracle)
            if decision is None:  # nothing reachable: the episode cannot continue
                return
            cands, dists, best = decision.candidates, decision.distances, decision.optimal_id
            choice = policy.choose(pose, cands, dists)
            if choice.escape:
                traj.escapes += 1
                self.escapes += 1
                before = traj.steps_used
                traj.record(pose, self._act(choice.action, traj))
                self.escape_steps += traj.steps_used - before
            else:
                g = certainty(dists)
                traj.samples.append(self._sample(ep, traj, step, obs, cands, dists, best, g, goal[0], goal[1], unit))
                if is_ambiguous(dists, g, cfg.backtracking.certainty_threshold, cfg.backtracking.distance_tolerance) and best_alternative(choice.reached, choice.chosen_id) is not None:
                    points.append(
                        BranchPoint(traj.branch, step, pose, replace(explored, explored=explored.explored.copy()),
                                    cands, dists, g, choice.reached, choice.chosen_id, traj.steps_used,
                                    traj.path_length, depth, policy.snapshot())
                    )
                traj.record(pose, self._act(choice.action, traj))
            policy.observed(sim.pose)
            obs = sim.observe() if self._last_obs is None else self._last_obs
            step += 1

    def _kinematics(self) -> Kinematics:
        """The simulator's agent motion in its current scene: the one source of the turn and
        step sizes the policy predicts with and the controller executes."""
        return sim_kinematics(self.sim)

    def _act(self, action: PolarAction, traj: Trajectory, start: Pose | None = None) -> float:
        """Execute ``action`` (Algorithm 1) from the current pose or ``start``; metres moved."""
        kin = getattr(self.sim, "kinematics", None) if self.cfg.fast_execute else None
        if kin is not None:
            return self._run_on_kinematics(kin, action, traj, start)
        if start is not None:
            self.sim.reset_to(self.sim.scene_id, start)
        ex = execute(
            self.sim, action, self.sim_turn_deg, self.sim_forward,
            max_steps=self.cfg.max_primitive_steps - traj.steps_used,
        )
        traj.steps_used += ex.num_steps
        traj.path_length += ex.moved
        self._last_obs = ex.observation
        return ex.moved

    def _run_on_kinematics(self, kin: Kinematics, action: PolarAction, traj: Trajectory, start: Pose | None) -> float:
        """``fast_execute``: a simulator that exposes the ``kinematics`` it steps by (the
        procedural backend) runs the primitives on it and renders only the final pose (the
        intermediate frames are never looked at; poses, collisions and step counts are
        identical to stepping the simulator)."""
        plan = translate(action, kin.config.turn_deg, kin.config.forward_step)
        plan = plan[: max(0, self.cfg.max_primitive_steps - traj.steps_used)]
        pose = self.sim.pose if start is None else start
        moved = 0.0
        for prim in plan:
            pose, _, m = kin.step(pose, prim)
            moved += m
        self._last_obs = self.sim.reset_to(self.sim.scene_id, pose)
        traj.steps_used += len(plan)
        traj.path_length += moved
        return moved

    @property
    def sim_turn_deg(self) -> float:
        return self._kinematics().config.turn_deg

    @property
    def sim_forward(self) -> float:
        return self._kinematics().config.forward_step

    # ------------------------------------------------------------------ one episode
    def run_episode(self, ep: Episode, unit: int) -> UnitResult:
        cfg = self.cfg
        stats = UnitStats(unit=unit, episode_id=ep.episode_id, category=ep.goal_category)
        self._last_obs = None
        goal_rgb = goal_png = None
        if ep.task == "iin":
            if ep.goal_image_pose is None:
                raise ValueError(f"IIN episode {ep.episode_id} has no goal_image_pose")
            self.sim.reset_to(ep.scene_id, ep.start)
            gobs = self.sim.render_at(ep.goal_image_pose)
            verdict = self.goal_filter.check(gobs.rgb, gobs.instance, ep.goal_object_ids, ep.goal_category)
            if not verdict.keep:
                stats.filtered[verdict.reason or "goal_image"] = 1
                return UnitResult(unit, [], stats)
            goal_rgb, goal_png = gobs.rgb, encode_image(gobs.rgb, cfg)
        self._last_obs = self.sim.reset_to(ep.scene_id, ep.start)
        oracle = EpisodeOracle(self.sim.navgrid, ep.goal_view_points, self.fields)
        explored = ExploredMap.for_navgrid(self.sim.navgrid, cfg.explored_map)
        points: list[BranchPoint] = []
        root = Trajectory("0", None, None)
        self._run(ep, oracle, root, ep.start, explored, 0, points, 1, (goal_rgb, goal_png), unit, self._policy(oracle))
        stats.success = root.success
        stats.spl = success_spl(root.success, float(ep.geodesic_distance), root.path_length)
        stats.primitive_steps = root.steps_used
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
            traj = Trajectory(f"{bp.branch}.{bp.step}", bp.branch, bp.step, steps_used=bp.steps_used, path_length=bp.path_length)
            self._last_obs = None
            policy = self._policy(oracle, replace(bp.policy, visited=list(bp.policy.visited)))
            policy.state.last = alt  # the branch took the alternative at this decision
            traj.record(bp.pose, self._act(bp.candidates[alt].action, traj, start=bp.pose))
            policy.observed(self.sim.pose)
            sub = points if bp.depth + 1 <= cfg.backtracking.max_depth else []
            self._run(ep, oracle, traj, self.sim.pose, bp.explored, bp.step + 1, sub, bp.depth + 1,
                      (goal_rgb, goal_png), unit, policy)
            stats.branches_run += 1
            stats.branches_succeeded += traj.success
            trajectories.append(traj)
        stats.ambiguous_points = sum(1 for p in points if p.branch == "0")
        samples: list[RFTSample] = []
        escapes = sum(t.escapes for t in trajectories)  # decisions without a sample, all trajectories run
        if escapes:
            stats.filtered["escape_decision"] = escapes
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
            stats.trajectories += 1
        stats.samples = len(samples)
        return UnitResult(unit, samples, stats)


def success_spl(success: bool, shortest: float, path: float) -> float:
    """SPL of one trajectory: S * l / max(l, p) (habitat's definition)."""
    return float(success) * shortest / max(shortest, path, 1e-9) if math.isfinite(shortest) else 0.0
