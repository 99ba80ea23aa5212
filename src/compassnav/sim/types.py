"""Value types every simulator backend speaks.

Frame convention (see DESIGN.md): ground plane (x, y) in metres, z up, yaw in radians
counter-clockwise from +x. Grids are indexed ``[row, col]`` with row along +y and col
along +x; cell ``(i, j)`` has its centre at ``origin + ((j + 0.5) * cell, (i + 0.5) * cell)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

GOAL_CATEGORIES: tuple[str, ...] = ("chair", "bed", "toilet", "sofa", "potted_plant", "tv_monitor")
"""The paper's six goal categories (HM3D ObjectNav / IIN; habitat names the plant "plant")."""


class PrimitiveAction(IntEnum):
    """habitat-sim's primitive actions, in habitat's order."""

    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


def wrap_angle(angle: float) -> float:
    """Normalise an angle to (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@dataclass(frozen=True)
class Pose:
    """Agent pose on the ground plane: position (x, y) in metres and heading yaw (rad)."""

    x: float
    y: float
    yaw: float

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y], dtype=np.float64)

    @property
    def heading(self) -> np.ndarray:
        """Unit vector the agent faces."""
        return np.array([math.cos(self.yaw), math.sin(self.yaw)], dtype=np.float64)

    def moved(self, distance: float, turn: float = 0.0) -> Pose:
        """Pose after turning by ``turn`` (left positive) then moving ``distance`` forward."""
        yaw = wrap_angle(self.yaw + turn)
        return Pose(self.x + distance * math.cos(yaw), self.y + distance * math.sin(yaw), yaw)

    def to_list(self) -> list[float]:
        return [float(self.x), float(self.y), float(self.yaw)]


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole camera with square pixels, defined by image size and horizontal FOV."""

    width: int
    height: int
    hfov: float  # radians

    @property
    def fx(self) -> float:
        return (self.width / 2.0) / math.tan(self.hfov / 2.0)

    @property
    def fy(self) -> float:
        return self.fx

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0

    @property
    def vfov(self) -> float:
        return 2.0 * math.atan((self.height / 2.0) / self.fy)

    def matrix(self) -> np.ndarray:
        """The 3x3 intrinsics matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass
class Observation:
    """One sensor reading.

    ``depth`` is z-depth along the optical axis in metres (habitat's convention); 0 means
    no return. ``instance`` holds the :class:`SceneObject` id per pixel, 0 for structure.
    """

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres
    instance: np.ndarray  # (H, W) int32
    pose: Pose


@dataclass
class StepResult:
    """Outcome of one primitive action."""

    observation: Observation
    collided: bool
    moved: float = 0.0  # metres actually travelled


@dataclass
class SceneObject:
    """An object in a scene that can be a goal or a distractor.

    ``footprint`` is the (4, 2) oriented rectangle the object covers on the floor;
    ``view_points`` are the (N, 2) navigable positions within the success distance from
    which the object is visible (habitat's ObjectNav view points).
    """

    id: int
    category: str
    center: np.ndarray  # (3,) x, y, z of the bounding-box centre
    size: np.ndarray  # (3,) extent along the object's own axes
    yaw: float
    room: str
    footprint: np.ndarray = field(default_factory=lambda: np.zeros((4, 2)))
    view_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def position(self) -> np.ndarray:
        return np.asarray(self.center[:2], dtype=np.float64)


@dataclass
class Episode:
    """One navigation episode (ObjectNav or Instance-Image-Goal).

    ``goal_view_points`` (N, 2) are the view points of every goal instance (all instances
    of the category for ObjectNav, the one instance for IIN); success and SPL are
    measured against them. ``geodesic_distance`` is start -> nearest view point.
    """

    episode_id: str
    scene_id: str
    task: str  # "objectnav" | "iin"
    start: Pose
    goal_category: str
    goal_object_ids: tuple[int, ...]
    goal_view_points: np.ndarray
    geodesic_distance: float
    euclidean_distance: float
    goal_image_pose: Pose | None = None  # IIN: where the goal image is rendered from
    seed: int = 0
