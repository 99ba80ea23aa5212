"""Value types every simulator backend speaks.

Frame convention (docs/architecture.md, "Frames, units, angles"): ground plane (x, y) in metres, z up, yaw in radians
counter-clockwise from +x. Grids are indexed ``[row, col]`` with row along +y and col
along +x; cell ``(i, j)`` has its centre at ``origin + ((j + 0.5) * cell, (i + 0.5) * cell)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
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


@dataclass(frozen=True)
class Camera:
    """The agent's camera: pinhole ``intrinsics``, ``height`` metres above the floor over
    the agent's centre, looking along the agent's heading tilted by ``pitch`` radians
    (negative = down, as habitat and VLMNav; no roll).

    Frames: the **agent frame** has its origin on the floor under the agent, x forward,
    y left, z up (a polar action (r, theta) lands at ``(r cos theta, r sin theta, 0)``);
    the **camera frame** is OpenCV's (x right, y down, z along the optical axis). Depth
    images hold the camera-frame z in metres. Pixel coordinates are continuous with pixel
    (row, col)'s centre at ``(col + 0.5, row + 0.5)``.
    """

    intrinsics: CameraIntrinsics
    height: float
    pitch: float = 0.0

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def image_height(self) -> int:
        return self.intrinsics.height

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit (right, up, forward) camera axes in the agent frame."""
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        return np.array([0.0, -1.0, 0.0]), np.array([-s, 0.0, c]), np.array([c, 0.0, s])

    def world_axes(self, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Eye position and (right, up, forward) camera axes in the world frame at ``pose``."""
        cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
        rot = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        right, up, forward = (rot @ a for a in self.axes())
        return np.array([pose.x, pose.y, self.height]), right, up, forward

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) agent-frame points -> ((N, 2) continuous pixel (u, v), (N,) camera z).

        Points with z <= 0 are behind the camera: their pixels are meaningless."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - np.array([0.0, 0.0, self.height])
        right, up, forward = self.axes()
        x, y, z = p @ right, -(p @ up), p @ forward
        k = self.intrinsics
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([k.cx + k.fx * x / z, k.cy + k.fy * y / z], axis=1)
        return uv, z

    def unproject(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Agent-frame points (..., 3) seen at continuous pixels (u, v) with z-depth ``depth``."""
        d = np.asarray(depth, dtype=np.float64)
        k = self.intrinsics
        xc = (np.asarray(u, dtype=np.float64) - k.cx) / k.fx * d
        yc = (np.asarray(v, dtype=np.float64) - k.cy) / k.fy * d
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        return np.stack([d * c + yc * s, -xc, self.height + d * s - yc * c], axis=-1)

    def point_height(self, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Height above the floor of the surface seen at row coordinate ``v`` with z-depth
        ``depth`` (VLMNav ``depth_to_height`` with the full camera pose; columns do not
        matter without roll): ``height + depth * height_slope(v)``. Keeps ``depth``'s
        float dtype (float32 images stay float32)."""
        d = np.asarray(depth)
        dt = d.dtype if d.dtype.kind == "f" else np.dtype(np.float64)
        return dt.type(self.height) + d.astype(dt, copy=False) * self.height_slope(v, dt)

    def height_slope(self, v: np.ndarray, dtype=np.float64) -> np.ndarray:
        """Metres of height per metre of z-depth at row coordinate ``v``:
        ``sin(pitch) - (v - cy) / fy * cos(pitch)`` (``-(v - cy) / fy`` when level)."""
        dt = np.dtype(dtype)
        k = self.intrinsics
        yc = (np.asarray(v, dtype=dt) - dt.type(k.cy)) / dt.type(k.fy)
        return dt.type(math.sin(self.pitch)) - yc * dt.type(math.cos(self.pitch))

    def pixel_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Per pixel centre, the (right, up) camera-frame offsets of a ray with unit
        component along the optical axis: direction = xc * right + yc * up + forward, so a
        hit at parameter t has z-depth t. Both (H * W,) float64, row-major, row 0 at the top."""
        k = self.intrinsics
        cols, rows = np.meshgrid(np.arange(k.width) + 0.5, np.arange(k.height) + 0.5)
        return ((cols - k.cx) / k.fx).ravel(), (-(rows - k.cy) / k.fy).ravel()

    @property
    def horizon_v(self) -> float:
        """Image row coordinate of the horizon (where floor rays vanish)."""
        return self.intrinsics.cy + self.intrinsics.fy * math.tan(self.pitch)

    @property
    def lowest_ray_angle(self) -> float:
        """Angle below the horizontal of the bottom image edge's ray, radians: the floor is
        in view only if this is positive."""
        return self.intrinsics.vfov / 2.0 - self.pitch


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


class DeferredObservation(Observation):
    """An :class:`Observation` whose instance ids are computed on first read.

    A renderer that draws ids in a pass of their own (``gl``) leaves them undrawn until a
    consumer asks: most decision frames are only looked at (RGB) and measured (depth).
    ``instance_fn()`` must give the ids of this frame whenever it is called (the
    simulator's renderers are deterministic); after the first read it is dropped and the
    ids are a plain attribute. Pickling and copying store the ids, not the function (as an
    :class:`Observation`); ``dataclasses.replace`` works as on an :class:`Observation`.
    """

    def __init__(self, rgb: np.ndarray, depth: np.ndarray, pose: Pose,
                 instance_fn: Callable[[], np.ndarray] | None = None, *, instance: np.ndarray | None = None) -> None:
        if (instance_fn is None) == (instance is None):
            raise TypeError("DeferredObservation needs exactly one of instance_fn and instance")
        self.rgb = rgb
        self.depth = depth
        self.pose = pose
        self._instance: np.ndarray | None = instance
        self._instance_fn: Callable[[], np.ndarray] | None = instance_fn
        self.instance_read = False  # whether a consumer has read the ids (tells a simulator what its consumer reads)

    @property
    def instance(self) -> np.ndarray:  # type: ignore[override]
        self.instance_read = True
        if self._instance_fn is not None:
            self._instance = self._instance_fn()
            self._instance_fn = None
        return self._instance  # type: ignore[return-value]

    @instance.setter
    def instance(self, value: np.ndarray) -> None:
        self._instance, self._instance_fn = value, None

    @property
    def instance_pending(self) -> bool:
        """True until the ids have been computed (reading them computes them)."""
        return self._instance_fn is not None

    def __reduce__(self):
        return (Observation, (self.rgb, self.depth, self.instance, self.pose))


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
