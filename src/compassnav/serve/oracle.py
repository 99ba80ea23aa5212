"""The ground truth of a server started beside the simulator it serves (``oracle_sim``).

Only for tests and the simulated robot loop: a session names one of the simulator's
episodes (``oracle_episode``: episode ``index`` of ``split``, numbered as ``eval run``,
``decide`` and ``sim-robot`` number them: :func:`~compassnav.sim.episodes.split_episode`), and every step is annotated with the oracle's distances, the goal distance
and the instance mask rendered at the reported pose, so the oracle policy (the
oracle-greedy rule of GenData and evaluation) and the oracle stop can run. A real robot
has none of this; the server refuses ``oracle`` specs without ``oracle_sim``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from compassnav.decision.goal_view import episode_goal_photo
from compassnav.decision.greedy import GreedyPolicy
from compassnav.decision.oracle import EpisodeOracle
from compassnav.rollout.oracle_agent import greedy_policy
from compassnav.rollout.runner import EpisodeRunner, RolloutConfig
from compassnav.serve.config import ServeConfig
from compassnav.sim.episodes import episode_by_id, split_episode
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.types import Episode, Pose


@dataclass
class EpisodeTruth:
    """One session's episode on the simulator."""

    episode: Episode
    oracle: EpisodeOracle
    greedy: GreedyPolicy | None  # the oracle policy's step rule (None: another policy)


class SimOracle:
    """The simulator beside the server (one; calls are serialised: a simulator is not
    thread-safe)."""

    def __init__(self, cfg: ServeConfig) -> None:
        from compassnav.sim.factory import make_simulator  # noqa: PLC0415

        self.cfg = cfg
        self.sim = make_simulator(cfg.sim)
        self.runner = EpisodeRunner(self.sim, RolloutConfig(apm=cfg.apm, explored_map=cfg.explored_map),
                                    DistanceFieldCache())
        self._lock = threading.Lock()

    def close(self) -> None:
        self.sim.close()

    def episode(self, split: str, index: int, task: str, episode_id: str | None = None) -> EpisodeTruth:
        """Episode ``index`` of ``split`` (as every command numbers them), or ``episode_id``."""
        with self._lock:
            if episode_id is not None:
                ep = episode_by_id(self.sim, episode_id, self.cfg.sim.episodes, self.runner.fields)
                if ep.task != task:
                    raise ValueError(f"episode {episode_id} is a {ep.task} episode, the session's task is {task}")
            else:
                ep = split_episode(self.sim, split, index, task, self.cfg.seed, self.cfg.sim.episodes,
                                   self.runner.fields)
            oracle = self.runner.oracle(ep)
            greedy = greedy_policy(self.runner, oracle, self.cfg.greedy) if self.cfg.policy == "oracle" else None
            return EpisodeTruth(ep, oracle, greedy)

    def goal_image(self, truth: EpisodeTruth):
        """An IIN episode's goal photo, as evaluation renders it."""
        with self._lock:
            return episode_goal_photo(self.sim, truth.episode, self.cfg.sim.episodes).rgb

    @property
    def success_distance(self) -> float:
        return self.sim.success_distance

    def instance(self, t: EpisodeTruth, pose: Pose) -> np.ndarray:
        """The instance mask the simulator renders at ``pose`` in ``t``'s scene (the oracle
        stop's view; a robot's frame has none)."""
        with self._lock:
            self.sim.load_scene(t.episode.scene_id)
            return self.sim.render_at(pose).instance
