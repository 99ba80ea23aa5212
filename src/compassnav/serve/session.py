"""A navigation session: one robot's episode on the server.

A session keeps what the paper's loop remembers between decisions (the explored map, the
turn-around cooldown, the stop protocol's last answer, the prompt history), so a robot
sends only its current frame and odometry pose. :meth:`NavSession.step` is one decision:
perceive (explored map + APM, and beside a simulator the oracle's distances:
:func:`~compassnav.rollout.perception.perceive_step`, the evaluation's own step), decide
(:class:`~compassnav.policy.navigator.Navigator`, as evaluation), and translate the
choice into Algorithm 1's primitives for the robot's controller. Steps of one session
are serialised; a second concurrent step of the same session is refused (409), not
queued, because its pose would be stale by the time it ran.

:class:`SessionStore` holds the sessions, bounded in number and expiring when unused.
"""

from __future__ import annotations

import secrets
import threading
import time
from dataclasses import dataclass

import numpy as np

from compassnav.decision.config import ExploredMapConfig
from compassnav.decision.controller import translate
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.truth import GroundTruth
from compassnav.policy.navigator import Decision, Navigator, greedy_picker
from compassnav.rollout.perception import perceive_step
from compassnav.serve.oracle import EpisodeTruth, SimOracle
from compassnav.sim.config import AgentConfig
from compassnav.sim.types import Camera, Observation, Pose


class SessionBusy(RuntimeError):
    """A step of this session is already running."""


class SessionNotFound(KeyError):
    """No such session (never created, closed or expired)."""


class SessionLimit(RuntimeError):
    """The server holds its maximum number of sessions."""


@dataclass(frozen=True)
class StepResult:
    step: int
    decision: Decision
    primitives: list[str]


class NavSession:
    def __init__(self, session_id: str, navigator: Navigator, agent: AgentConfig, explored_cfg: ExploredMapConfig,
                 map_size_m: float, oracle: SimOracle | None = None, truth: EpisodeTruth | None = None) -> None:
        """``navigator`` decides (its camera is the robot's); ``agent`` is the robot's body."""
        self.id, self.navigator, self.agent = session_id, navigator, agent
        self.camera: Camera = navigator.camera
        self.apm = navigator.apm.for_agent(agent.radius)
        self.explored_cfg, self.map_size_m = explored_cfg, map_size_m
        self.oracle, self.truth = oracle, truth
        self.explored: ExploredMap | None = None  # centred on the first pose the robot reports
        self.steps = 0
        self.last_used = time.monotonic()
        self._lock = threading.Lock()

    @property
    def busy(self) -> bool:
        """A step is being computed (the session must not expire under it)."""
        return self._lock.locked()

    def close(self) -> None:
        self.navigator.close()
        self.navigator.policy.close()
        self.navigator.stop.close()

    def step(self, rgb: np.ndarray, depth: np.ndarray, pose: Pose,
             cancelled: threading.Event | None = None) -> StepResult:
        """One decision on the robot's frame at ``pose`` (odometry); ``cancelled`` (set when
        the server gave up on the step) stops it before its next model call."""
        if not self._lock.acquire(blocking=False):
            raise SessionBusy(f"session {self.id} is already computing a step")
        try:
            self.last_used = time.monotonic()
            if self.explored is None:
                self.explored = ExploredMap.around(pose, self.map_size_m, self.explored_cfg)
            beside = self.oracle is not None and self.truth is not None  # a simulator's ground truth
            seen = perceive_step(depth, self.camera, pose, self.explored, self.apm,
                                 self.truth.oracle if beside else None)
            truth = pick = None
            if beside:
                obs = Observation(rgb, depth, self.oracle.instance(self.truth, pose), pose)
                view = seen.view(self.truth.episode, self.steps, obs, 0)
                truth = GroundTruth.of(view, self.truth.oracle, self.oracle.success_distance)
                if self.truth.greedy is not None:
                    if self.steps:
                        self.truth.greedy.moved_to(pose)  # where the last action really left the robot
                    pick = greedy_picker(self.truth.greedy, view)
            decision = self.navigator.decide(rgb, pose, seen.candidates, truth, pick, cancelled)
            choice = decision.choice
            primitives = [] if choice.stop else [p.name.lower() for p in translate(choice.action, self.agent)]
            result = StepResult(self.steps, decision, primitives)
            if not choice.stop:
                self.navigator.observed(self.steps, choice)
            self.steps += 1
            self.last_used = time.monotonic()
            return result
        finally:
            self._lock.release()


class SessionStore:
    """Open sessions by id (unguessable ids), at most ``max_sessions``, each expiring
    ``ttl_s`` after its last use."""

    def __init__(self, max_sessions: int, ttl_s: float) -> None:
        self.max_sessions, self.ttl_s = max_sessions, ttl_s
        self._sessions: dict[str, NavSession] = {}
        self._lock = threading.Lock()

    def new_id(self) -> str:
        return secrets.token_urlsafe(16)

    def add(self, session: NavSession) -> None:
        self.expire()
        with self._lock:
            if len(self._sessions) >= self.max_sessions:
                raise SessionLimit(f"the server holds its maximum of {self.max_sessions} sessions; close one "
                                   f"(DELETE) or wait {self.ttl_s:.0f} s for an unused one to expire")
            self._sessions[session.id] = session

    def get(self, session_id: str) -> NavSession:
        self.expire()
        with self._lock:
            s = self._sessions.get(session_id)
        if s is None:
            raise SessionNotFound(session_id)
        return s

    def remove(self, session_id: str, wait: bool = True) -> None:
        """Close and forget a session. ``wait=False`` closes it on a thread of its own: a
        session whose step timed out may still wait on a model call, and closing waits for
        that call (its Stop Agent thread), which must not hold up the event loop and the 504."""
        with self._lock:
            s = self._sessions.pop(session_id, None)
        if s is None:
            raise SessionNotFound(session_id)
        if wait:
            s.close()
        else:
            threading.Thread(target=s.close, name=f"close-{session_id[:8]}", daemon=True).start()

    def expire(self) -> None:
        now = time.monotonic()
        with self._lock:
            old = [k for k, s in self._sessions.items()
                   if now - s.last_used > self.ttl_s and not s.busy]
            gone = [self._sessions.pop(k) for k in old]
        for s in gone:
            s.close()

    def __len__(self) -> int:
        with self._lock:
            return len(self._sessions)

    def close(self) -> None:
        with self._lock:
            gone, self._sessions = list(self._sessions.values()), {}
        for s in gone:
            s.close()
