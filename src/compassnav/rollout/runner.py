"""The one episode loop: perceive -> choose -> execute -> record.

Every consumer of the paper's decision loop runs this loop: GenData (the oracle-greedy
chooser plus its recorder and backtracking), teacher distillation (a teacher chooser),
``compassnav decide`` and evaluation. One iteration is one decision (docs/architecture.md,
"From the authors' code"):

1. **perceive**: update the explored map with the frame, propose candidates (APM) and
   annotate each with its geodesic distance (oracle);
2. **choose**: ask the :class:`~compassnav.decision.choice.Chooser` (``None`` gives up,
   STOP ends the episode);
3. **execute**: Algorithm 1 on the simulator, truncated at the primitive budget;
4. **record**: update the measures and yield a
   :class:`~compassnav.decision.choice.DecisionStep`.

It ends with STOP (with ``auto_stop``, the oracle's stop: the agent is within the success
distance before deciding), at the primitive-step budget, after ``max_decisions``, or when
the chooser gives up; :attr:`Rollout.outcome` says which, :attr:`Rollout.pose` where. With
``fast_execute`` a frame is rendered only when a decision needs it, so the simulator may be
left at the last decision pose: read the final pose from the rollout, not the simulator.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from enum import Enum

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.decision.apm import ActionProposalConfig
from compassnav.decision.choice import Chooser, DecisionStep, DecisionView
from compassnav.decision.controller import Execution, execute, replay
from compassnav.decision.explore_map import ExploredMap, ExploredMapConfig
from compassnav.decision.oracle import EpisodeOracle
from compassnav.rollout.measures import EpisodeState, Measures, within_success_distance
from compassnav.rollout.perception import perceive_step
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Observation, Pose


class RolloutConfig(StrictModel):
    """The decision loop: how the agent perceives, and the episode budget."""

    max_primitive_steps: int = Field(500, ge=1, le=100_000, description="episode budget in primitive steps (paper App. B: 500)")
    apm: ActionProposalConfig = ActionProposalConfig()
    explored_map: ExploredMapConfig = ExploredMapConfig()
    fast_execute: bool = Field(
        True,
        description="run an action's primitives on the simulator's kinematics and render only the next decision "
        "frame (the protocol promises step() moves by them: identical poses, collisions and step counts)",
    )


class Outcome(str, Enum):
    """Why a rollout ended."""

    STOPPED = "stopped"  # STOP: the chooser's, or the oracle's automatic stop
    BUDGET = "budget"  # the primitive-step budget is spent
    DECISION_CAP = "decision_cap"  # max_decisions reached
    GAVE_UP = "gave_up"  # the chooser returned None


@dataclass
class Start:
    """Where a rollout begins: an episode's start, or a recorded state (a GenData branch)."""

    pose: Pose
    explored: ExploredMap
    step: int = 0  # index of the first decision
    steps_used: int = 0  # primitive steps already spent


class Rollout:
    """One run of the loop; iterate it for the :class:`DecisionStep`s. After the loop,
    :attr:`outcome` says why it ended and :attr:`measures` hold the episode's measures."""

    def __init__(self, runner: EpisodeRunner, episode: Episode, chooser: Chooser, oracle: EpisodeOracle,
                 start: Start, max_decisions: int | None, auto_stop: bool, measures: Measures) -> None:
        self.runner, self.episode, self.chooser, self.oracle = runner, episode, chooser, oracle
        self.start, self.max_decisions, self.auto_stop = start, max_decisions, auto_stop
        self.measures = measures
        # the APM clears this simulator's agent (its scene is loaded: the oracle was built on it)
        self.apm = runner.config.apm.for_agent(runner.sim.kinematics.config.radius)
        self.outcome: Outcome | None = None
        self.steps_used = start.steps_used
        self.decisions = 0
        self.pose = start.pose  # where the agent is (after the loop: where the episode ended)

    def __iter__(self) -> Iterator[DecisionStep]:
        sim, cfg, ep = self.runner.sim, self.runner.config, self.episode
        explored = self.start.explored
        obs: Observation | None = sim.reset_to(ep.scene_id, self.start.pose)
        state = EpisodeState(ep, self.oracle, sim.success_distance, self.pose)
        self.measures.reset(state)
        while True:
            pose = self.pose
            if self.auto_stop and within_success_distance(self.measures["distance_to_goal"], sim.success_distance):
                self._end(Outcome.STOPPED, state)
                return
            if self.steps_used >= cfg.max_primitive_steps:
                self._end(Outcome.BUDGET, state)
                return
            if self.max_decisions is not None and self.decisions >= self.max_decisions:
                self._end(Outcome.DECISION_CAP, state)
                return
            if obs is None:  # rendered only now that a decision needs it (the last move's frame never is)
                obs = sim.reset_to(ep.scene_id, pose)
            view = self.runner.perceive(ep, self.start.step + self.decisions, obs, pose, explored, self.oracle,
                                        self.steps_used, self.apm)
            choice = self.chooser.choose(view)
            if choice is None:
                self._end(Outcome.GAVE_UP, state)
                return
            if choice.stop:
                self._end(Outcome.STOPPED, state)
                return
            ex = self.runner.act(choice.action, cfg.max_primitive_steps - self.steps_used)
            self.steps_used += ex.num_steps
            self.decisions += 1
            self.pose = state.pose = ex.final_pose
            state.moved = ex.moved
            self.measures.update(state)
            step = DecisionStep(view, choice, ex, self.steps_used)
            self.chooser.observed(step)
            yield step
            obs = ex.observation if ex.observation is not None and ex.observation.pose == self.pose else None

    def _end(self, outcome: Outcome, state: EpisodeState) -> None:
        self.outcome = outcome
        state.moved, state.stopped = 0.0, outcome is Outcome.STOPPED
        self.measures.update(state)

    def run(self) -> Rollout:
        """Run to the end, discarding the steps; returns ``self``."""
        for _ in self:
            pass
        return self


class EpisodeRunner:
    """Runs choosers over episodes on one simulator (distance fields cached across episodes)."""

    def __init__(self, sim: Simulator, config: RolloutConfig | None = None,
                 fields: DistanceFieldCache | None = None) -> None:
        self.sim = sim
        self.config = config if config is not None else RolloutConfig()
        self.fields = fields if fields is not None else DistanceFieldCache()  # an empty cache is falsy

    def oracle(self, episode: Episode) -> EpisodeOracle:
        """The episode's distance oracle (loads its scene)."""
        self.sim.load_scene(episode.scene_id)
        return EpisodeOracle(self.sim.navgrid, episode.goal_view_points, self.fields)

    def start(self, episode: Episode) -> Start:
        """The episode's start with an empty explored map (loads its scene)."""
        self.sim.load_scene(episode.scene_id)
        return Start(episode.start, ExploredMap.for_navgrid(self.sim.navgrid, self.config.explored_map))

    def rollout(self, episode: Episode, chooser: Chooser, oracle: EpisodeOracle | None = None,
                start: Start | None = None, max_decisions: int | None = None, auto_stop: bool = True,
                measures: Measures | None = None) -> Rollout:
        """A rollout of ``chooser`` on ``episode`` (from ``start``, default its start).

        ``auto_stop`` stops the agent within the success distance before it decides (the
        oracle's stop, used by GenData and ``decide``); evaluation of a model turns it off
        and lets the chooser (or a Stop Agent) say STOP."""
        oracle = oracle if oracle is not None else self.oracle(episode)
        start = start if start is not None else self.start(episode)
        return Rollout(self, episode, chooser, oracle, start, max_decisions, auto_stop,
                       measures if measures is not None else Measures())

    def perceive(self, episode: Episode, step: int, obs: Observation, pose: Pose, explored: ExploredMap,
                 oracle: EpisodeOracle, steps_used: int, apm: ActionProposalConfig) -> DecisionView:
        """Update the explored map with the frame, propose candidates (``apm`` resolved for
        the simulated agent), annotate them: :func:`~compassnav.rollout.perception.perceive_step`."""
        seen = perceive_step(obs.depth, self.sim.camera, pose, explored, apm, oracle)
        return seen.view(episode, step, obs, steps_used)

    def act(self, action, max_steps: int) -> Execution:
        """Algorithm 1 from the current pose, within ``max_steps`` primitives."""
        if self.config.fast_execute:
            return replay(self.sim, action, max_steps)
        return execute(self.sim, action, max_steps)
