"""A simulated robot base on the embedded simulator, without any transport: the body that
:class:`~compassnav.serve.ros.sim_robot.SimRobot` (ROS 2) and
:class:`~compassnav.serve.http_sim_robot.HttpSimRobot` (plain HTTP) put on the wire.

It loads one ObjectNav episode (:func:`~compassnav.sim.episodes.resolve_episode`: an index
numbered as ``eval run``, ``compassnav decide --split S --episode I --seed K`` and a server's
``oracle_episode`` number them, or an episode id), stands at its
start, integrates velocity commands like a differential-drive base (yaw by the turn rate;
position through the simulator's collision-aware kinematics, which stop or slide at
walls), renders RGB-D at its pose, and measures the distance to the goal with the
episode oracle (min of geodesic and Euclidean, the success measure).

Poses are in the simulator's world frame. Thread-safe: one thread may integrate while
another renders or reads the pose.
"""

from __future__ import annotations

import math
import threading

from compassnav.rollout import EpisodeRunner
from compassnav.rollout.measures import within_success_distance
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import resolve_episode
from compassnav.sim.factory import make_simulator
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.types import Observation, Pose, wrap_angle


class SimBase:
    """One episode's simulated base. Call :meth:`close` to release the simulator."""

    def __init__(self, sim_config: SimConfig | None = None, split: str = "val", episode: int | str = 0,
                 seed: int = 0) -> None:
        self.sim_config = sim_config if sim_config is not None else SimConfig()
        self.sim = make_simulator(self.sim_config)
        cache = DistanceFieldCache()
        try:
            self.episode = resolve_episode(self.sim, split, str(episode), "objectnav", seed, self.sim_config.episodes,
                                           cache)
            if self.episode.task != "objectnav":
                raise ValueError(f"episode {self.episode.episode_id}: the simulated robot runs ObjectNav episodes")
        except ValueError:
            self.sim.close()
            raise
        self._oracle = EpisodeRunner(self.sim, fields=cache).oracle(self.episode)
        self.sim.reset_to(self.episode.scene_id, self.episode.start)
        self._pose = self.episode.start
        self._lock = threading.Lock()
        self.collisions = 0  # integration steps the kinematics cut short

    @property
    def pose(self) -> Pose:
        with self._lock:
            return self._pose

    def integrate(self, linear: float, angular: float, dt: float) -> Pose:
        """Apply (m/s, rad/s) for ``dt`` seconds: turn, then move along the new heading
        (backwards along the reversed heading, keeping the heading)."""
        pose = self.pose
        moved = Pose(pose.x, pose.y, wrap_angle(pose.yaw + angular * dt))
        if linear != 0.0:
            back = linear < 0.0
            heading = Pose(moved.x, moved.y, wrap_angle(moved.yaw + math.pi)) if back else moved
            end, collided, _ = self.sim.kinematics.move(heading, abs(linear) * dt)
            moved = Pose(end.x, end.y, moved.yaw)
            self.collisions += int(collided)
        with self._lock:
            self._pose = moved
        return moved

    def render(self) -> Observation:
        """RGB and z-depth (metres, 0 = no return) at the current pose."""
        return self.sim.render_at(self.pose)

    def goal_distance(self) -> float:
        """Metres from the current pose to the goal (the success measure)."""
        return self._oracle.goal_distance(self.pose)

    @property
    def success(self) -> bool:
        return within_success_distance(self.goal_distance(), self.sim.success_distance)

    def info(self) -> dict[str, object]:
        ep = self.episode
        return {"scene_id": ep.scene_id, "episode_id": ep.episode_id, "goal": ep.goal_category,
                "start": ep.start.to_list(), "geodesic_distance": ep.geodesic_distance,
                "success_distance": self.sim.success_distance}

    def close(self) -> None:
        self.sim.close()
