"""Worlds the agent sees and moves in.

The door: the :class:`Simulator` protocol and its value types, the typed config, and
:func:`make_simulator`, which builds the backend a config asks for (the embedded
procedural houses by default, imported only then; their scene ids and splits live in
:mod:`compassnav.sim.procedural.scenes`). Geodesic distance lives in
:mod:`compassnav.sim.geodesic`, episodes in :mod:`compassnav.sim.episodes` and
:mod:`compassnav.sim.procedural.episode_sets`, grid kinematics in :mod:`compassnav.sim.kinematics`.
"""

from compassnav.sim.config import (
    VIEW_PROFILES,
    AgentConfig,
    CameraConfig,
    EpisodeConfig,
    HouseConfig,
    SimConfig,
)
from compassnav.sim.factory import make_simulator
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import (
    GOAL_CATEGORIES,
    Camera,
    CameraIntrinsics,
    Episode,
    Observation,
    Pose,
    PrimitiveAction,
    SceneObject,
    StepResult,
    wrap_angle,
)

__all__ = [
    "GOAL_CATEGORIES",
    "VIEW_PROFILES",
    "AgentConfig",
    "Camera",
    "CameraConfig",
    "CameraIntrinsics",
    "Episode",
    "EpisodeConfig",
    "HouseConfig",
    "NavigableGrid",
    "Observation",
    "Pose",
    "PrimitiveAction",
    "SceneObject",
    "SimConfig",
    "Simulator",
    "StepResult",
    "make_simulator",
    "wrap_angle",
]
