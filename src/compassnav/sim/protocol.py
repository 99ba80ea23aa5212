"""The ``Simulator`` protocol: everything data generation, evaluation and serving may ask of a world.

It follows gymnasium's minimal contract (``reset`` -> observation, ``step`` -> result)
with habitat ObjectNav's sensors and primitive actions, plus what the decision layer needs
to plan without rendering: the agent's motion model in the loaded scene
(:attr:`Simulator.kinematics`), the success radius, and a catalogue of scenes per split.
Callers outside ``sim/`` use only these members (``tests/test_layers.py`` checks that no
simulator attribute is probed with ``getattr``/``hasattr``). Backends: the embedded
procedural houses (:mod:`compassnav.sim.procedural`) and, in the tests, a flat-floor world
over an occupancy map; habitat-sim would be a third.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from compassnav.sim.kinematics import Kinematics
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import (
    Camera,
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

    # ------------------------------------------------------------------ the camera
    @property
    def camera(self) -> Camera:
        """The camera frames are rendered with: intrinsics, height above the floor, pitch.
        The decision layer projects and unprojects with it (rays, landing points, arrows)."""

    # ------------------------------------------------------------------ the task
    @property
    def success_distance(self) -> float:
        """Success radius (metres) to the nearest goal view point (the paper's 1 m)."""

    def scenes(self, split: str) -> Sequence[str]:
        """The scene ids of ``split`` (train / val / test), in a fixed order.

        Raises ValueError for a split this backend does not have."""

    # ------------------------------------------------------------------ the loaded scene
    @property
    def scene_id(self) -> str:
        """The loaded scene ("" before any)."""

    @property
    def objects(self) -> list[SceneObject]: ...

    @property
    def navgrid(self) -> NavigableGrid: ...

    @property
    def kinematics(self) -> Kinematics:
        """How the agent moves in the loaded scene: ``step`` moves exactly as
        ``kinematics.step`` does (turn and step sizes, radius, sliding in its ``config``), so
        callers may predict or replay primitives on it without rendering."""

    @property
    def pose(self) -> Pose: ...

    def load_scene(self, scene_id: str) -> None:
        """Make ``scene_id`` the loaded scene (its grid, objects and kinematics) without
        placing the agent; the pose is undefined until ``reset`` / ``reset_to``."""

    # ------------------------------------------------------------------ gym-like API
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

    def render_info(self) -> dict[str, str]:
        """What renders the frames (renderer name and driver), for the dataset manifest."""

    def close(self) -> None: ...
