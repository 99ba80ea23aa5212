"""``FrameMemo``: a simulator that does not render again a frame its owner asked it to keep.

GenData returns to recorded states: a backtracking branch starts at a branch point whose
frame the greedy trajectory already rendered, and a branch that runs into a recorded
state perceives that state's frame once more before it stops. Frames are a pure function
of (scene, pose) (the renderers are deterministic), so the owner keeps the observations
it will come back to (:meth:`FrameMemo.keep`) and ``reset_to`` / ``observe`` at exactly
that scene and pose return the kept observation instead of rasterising it again (a
960x540 frame is ~25 ms of llvmpipe, a 1920x1080 one ~80 ms).

The memo wraps any :class:`~compassnav.sim.protocol.Simulator`. It tracks the agent's pose
itself, so placing the agent on a kept frame renders nothing: ``kinematics`` and ``pose``
are all that :func:`~compassnav.decision.controller.replay` reads. ``step`` (the
rendering path) first puts the wrapped simulator where the memo says the agent is.

Kept observations are shared, not copied: the owner promises not to modify their arrays
(GenData only reads frames; the overlay draws on a copy). The memo holds at most
``max_bytes`` of frames (oldest dropped first); :meth:`clear` forgets them all.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from compassnav.sim.kinematics import Kinematics
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import (
    Camera,
    DeferredObservation,
    Episode,
    Observation,
    Pose,
    PrimitiveAction,
    SceneObject,
    StepResult,
)

DEFAULT_MAX_BYTES = 256 * 2**20
"""Frames kept at most: ~11 at 1920x1080 (RGB + depth + ids, ~22 MB each), ~46 at 960x540 -
more than one GenData unit comes back to."""


def observation_bytes(obs: Observation) -> int:
    """The frame's array bytes; ids not rendered yet count as if they were (as many bytes as
    the depth image), so measuring a frame does not render them."""
    pending = isinstance(obs, DeferredObservation) and obs.instance_pending
    ids = obs.depth.nbytes if pending else obs.instance.nbytes
    return int(obs.rgb.nbytes + obs.depth.nbytes + ids)


class FrameMemo:
    """A :class:`~compassnav.sim.protocol.Simulator` over ``sim`` that reuses kept frames."""

    def __init__(self, sim: Simulator, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        if max_bytes < 0:
            raise ValueError(f"max_bytes must be >= 0, got {max_bytes}")
        self.sim = sim
        self.max_bytes = int(max_bytes)
        self._frames: OrderedDict[tuple[str, Pose], Observation] = OrderedDict()
        self._bytes = 0
        self._pose: Pose | None = None  # where the agent is; None: wherever ``sim`` put it
        self.hits = 0  # frames served from the memo (not rendered)

    # ------------------------------------------------------------------ the memo
    def keep(self, obs: Observation) -> None:
        """Remember ``obs`` as the frame of the loaded scene at ``obs.pose``."""
        key = (self.sim.scene_id, obs.pose)
        if key in self._frames:
            self._frames.move_to_end(key)
            return
        size = observation_bytes(obs)
        if size > self.max_bytes:
            return
        self._frames[key] = obs
        self._bytes += size
        while self._bytes > self.max_bytes:
            _, old = self._frames.popitem(last=False)
            self._bytes -= observation_bytes(old)

    def kept(self, scene_id: str, pose: Pose) -> Observation | None:
        return self._frames.get((scene_id, pose))

    def clear(self) -> None:
        self._frames.clear()
        self._bytes = 0

    def __len__(self) -> int:
        return len(self._frames)

    # ------------------------------------------------------------------ the simulator
    @property
    def camera(self) -> Camera:
        return self.sim.camera

    @property
    def success_distance(self) -> float:
        return self.sim.success_distance

    def scenes(self, split: str) -> Sequence[str]:
        return self.sim.scenes(split)

    @property
    def scene_id(self) -> str:
        return self.sim.scene_id

    @property
    def objects(self) -> list[SceneObject]:
        return self.sim.objects

    @property
    def navgrid(self) -> NavigableGrid:
        return self.sim.navgrid

    @property
    def kinematics(self) -> Kinematics:
        return self.sim.kinematics

    @property
    def pose(self) -> Pose:
        return self.sim.pose if self._pose is None else self._pose

    def scene_models(self, scene_id: str) -> tuple[str, ...]:
        from compassnav.sim.assets.credits import scene_models  # noqa: PLC0415

        return scene_models(self.sim, scene_id)

    def load_scene(self, scene_id: str) -> None:
        if scene_id != self.sim.scene_id:
            self._pose = None  # the wrapped simulator's pose is undefined in a new scene, as ours
        self.sim.load_scene(scene_id)

    def reset(self, episode: Episode) -> Observation:
        return self.reset_to(episode.scene_id, episode.start)

    def reset_to(self, scene_id: str, pose: Pose) -> Observation:
        obs = self.kept(scene_id, pose)
        if obs is None:
            self._pose = None
            return self.sim.reset_to(scene_id, pose)
        self.sim.load_scene(scene_id)  # a no-op when loaded; the pose was navigable when kept
        self._pose = pose
        self.hits += 1
        return obs

    def _sync(self) -> None:
        """Put the wrapped simulator where the agent is (renders once, if the memo placed it)."""
        if self._pose is not None:
            pose, self._pose = self._pose, None
            self.sim.reset_to(self.sim.scene_id, pose)

    def step(self, action: PrimitiveAction) -> StepResult:
        self._sync()
        return self.sim.step(action)

    def observe(self) -> Observation:
        if self._pose is None:
            return self.sim.observe()
        return self.reset_to(self.sim.scene_id, self._pose)

    def render_at(self, pose: Pose) -> Observation:
        obs = self.kept(self.sim.scene_id, pose)
        if obs is None:
            return self.sim.render_at(pose)
        self.hits += 1
        return obs

    def geodesic_distance(self, points: np.ndarray, goal_points: np.ndarray) -> np.ndarray:
        return self.sim.geodesic_distance(points, goal_points)

    def render_info(self) -> dict[str, str]:
        return self.sim.render_info()

    def close(self) -> None:
        self.clear()
        self.sim.close()

    def __enter__(self) -> FrameMemo:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
