"""Worlds the agent sees and moves in.

The door: the :class:`Simulator` protocol and its value types, the typed config, scene
ids and splits, and :func:`make_simulator`, which builds the backend a config asks for
(the embedded procedural houses by default). Geodesic distance lives in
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
from compassnav.sim.procedural.scenes import SPLIT_RANGES, parse_scene_id, scene_id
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
    "SPLIT_RANGES",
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
    "parse_scene_id",
    "scene_id",
    "wrap_angle",
]
