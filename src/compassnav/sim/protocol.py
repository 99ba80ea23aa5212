"""The ``Simulator`` protocol: what data generation, evaluation and serving need of a world.

It follows gymnasium's minimal contract (``reset`` -> observation, ``step`` -> result)
with habitat ObjectNav's sensors and primitive actions. Backends: the embedded
procedural houses (:mod:`compassnav.sim.procedural`) and, optionally, habitat-sim.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import (
    CameraIntrinsics,
    Episode,
    Observation,
    Pose,
    PrimitiveAction,
    SceneObject,
    StepResult,
)


@runtime_checkable
class Simulator(Protocol):
    """A world an agent sees (RGB-D + instance ids) and moves in (primitive actions)."""

    @property
    def intrinsics(self) -> CameraIntrinsics: ...

    @property
    def camera_height(self) -> float: ...

    @property
    def scene_id(self) -> str: ...

    @property
    def objects(self) -> list[SceneObject]: ...

    @property
    def navgrid(self) -> NavigableGrid: ...

    @property
    def pose(self) -> Pose: ...

    def reset(self, episode: Episode) -> Observation:
        """Load the episode's scene and place the agent at its start."""

    def reset_to(self, scene_id: str, pose: Pose) -> Observation:
        """Load ``scene_id`` (if not loaded) and place the agent at ``pose``.

        Raises ValueError if the pose is not navigable.
        """

    def step(self, action: PrimitiveAction) -> StepResult:
        """Apply one primitive action; STOP leaves the agent where it is."""

    def observe(self) -> Observation:
        """Render the current pose without moving."""

    def render_at(self, pose: Pose) -> Observation:
        """Render from an arbitrary pose without moving the agent (goal images)."""

    def geodesic_distance(self, points: np.ndarray, goal_points: np.ndarray) -> np.ndarray:
        """(N,) geodesic metres from each point to the nearest goal point; inf if unreachable."""

    def close(self) -> None: ...
