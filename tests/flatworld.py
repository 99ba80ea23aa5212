"""``FlatWorldSimulator``: a second, minimal backend of the ``Simulator`` protocol (tests only).

It proves the simulator boundary: nothing here imports :mod:`compassnav.sim.procedural`. A
scene is a flat floor over a boolean occupancy map (walls and pillars: vertical prisms of
``WALL_HEIGHT``) plus a few axis-aligned boxes of the goal categories. Frames are rendered
analytically, one ray per image column through the map (exact cell traversal):

* a level pinhole camera at ``camera_height`` above the agent's centre; image column ``u``
  is the vertical plane at angle ``theta = atan((cx - u - 0.5) / fx)`` (left positive);
* along that plane a pixel row ``v`` descends ``tan = ((v + 0.5 - cy) / fy) / sqrt(1 + lat^2)``
  metres per horizontal metre (``lat = (u + 0.5 - cx) / fx``), so it meets the floor at
  horizontal range ``h / tan`` and a prism of height ``hp`` where its height ``h - r tan``
  lies in ``[0, hp]`` inside the prism's [enter, exit] range;
* depth is z-depth along the optical axis: ``range / sqrt(1 + lat^2)`` (= range * cos(theta)).

The agent moves by :class:`compassnav.sim.kinematics.Kinematics` (the backend-neutral grid
motion) on the map eroded by the agent radius; geodesic distance comes from
:class:`compassnav.sim.geodesic.DistanceFieldCache`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from compassnav.sim.config import SimConfig
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import (
    Camera,
    CameraIntrinsics,
    Episode,
    Observation,
    Pose,
    PrimitiveAction,
    SceneObject,
    StepResult,
)

WALL_HEIGHT = 2.6  # metres; above any camera, so a ray never sees past the first wall
WALL = -1  # label of wall cells in the scene's label grid (0 = floor, k > 0 = object id k)

FLOOR_RGB = np.array([150, 128, 105], dtype=np.float32)
WALL_RGB = np.array([205, 205, 195], dtype=np.float32)
CATEGORY_RGB: dict[str, tuple[int, int, int]] = {
    "chair": (200, 60, 40),
    "bed": (60, 90, 200),
    "toilet": (235, 235, 240),
    "sofa": (120, 60, 140),
    "potted_plant": (40, 160, 60),
    "tv_monitor": (30, 30, 30),
}


@dataclass(frozen=True)
class Box:
    """An axis-aligned goal object: ``center`` (x, y) on the floor, ``size`` (dx, dy, height)."""

    category: str
    center: tuple[float, float]
    size: tuple[float, float, float]


@dataclass
class FlatMap:
    """A flat-world scene: ``walls[i, j]`` True where cell (i, j) is a wall (rows along +y)."""

    walls: np.ndarray
    boxes: list[Box] = field(default_factory=list)
    origin: tuple[float, float] = (0.0, 0.0)
    cell: float = 0.05


# ----------------------------------------------------------------------------- maps


def carved(width_m: float, height_m: float, free_rects: Sequence[tuple[float, float, float, float]],
           cell: float = 0.05) -> np.ndarray:
    """A ``width_m`` x ``height_m`` block of wall with the (x0, y0, x1, y1) rectangles carved free."""
    h, w = round(height_m / cell), round(width_m / cell)
    walls = np.ones((h, w), dtype=bool)
    for x0, y0, x1, y1 in free_rects:
        walls[round(y0 / cell):round(y1 / cell), round(x0 / cell):round(x1 / cell)] = False
    return walls


def two_rooms() -> FlatMap:
    """Two 4.8 x 4 m rooms side by side joined by a 1 m door."""
    walls = carved(10.4, 4.4, [(0.2, 0.2, 5.0, 4.2), (5.2, 0.2, 10.2, 4.2), (5.0, 1.7, 5.2, 2.7)])
    boxes = [
        Box("chair", (1.0, 3.5), (0.5, 0.5, 0.9)),
        Box("tv_monitor", (2.6, 0.45), (1.2, 0.3, 1.1)),
        Box("bed", (9.0, 3.2), (2.0, 1.4, 0.6)),
        Box("toilet", (6.0, 0.6), (0.45, 0.7, 0.8)),
    ]
    return FlatMap(walls, boxes)


def l_corridor() -> FlatMap:
    """An L-shaped corridor, 1.4 m wide: 9 m along +x, then 8 m along +y."""
    walls = carved(9.4, 8.4, [(0.2, 0.2, 9.2, 1.6), (7.8, 0.2, 9.2, 8.2)])
    boxes = [
        Box("potted_plant", (0.5, 1.2), (0.4, 0.4, 1.0)),
        Box("sofa", (8.5, 7.6), (1.2, 0.8, 0.8)),
    ]
    return FlatMap(walls, boxes)


def pillar_hall(seed: int) -> FlatMap:
    """A 8 x 8 m hall with a few seeded 0.3 m pillars and three goal objects."""
    rng = np.random.default_rng(seed)
    walls = carved(8.4, 8.4, [(0.2, 0.2, 8.2, 8.2)])
    cell = 0.05
    for _ in range(5):
        x, y = rng.uniform(2.0, 6.4, size=2)
        walls[round(y / cell):round((y + 0.3) / cell), round(x / cell):round((x + 0.3) / cell)] = True
    boxes = [
        Box("sofa", (1.4, 7.4), (1.6, 0.8, 0.8)),
        Box("chair", (7.4, 1.0), (0.5, 0.5, 0.9)),
        Box("potted_plant", (7.6, 7.6), (0.4, 0.4, 1.0)),
    ]
    return FlatMap(walls, boxes)


def empty_room(width_m: float = 10.0, depth_m: float = 10.0) -> FlatMap:
    """An empty ``width_m`` x ``depth_m`` room (inner faces at x, y = 0.2 and 0.2 + size)."""
    return FlatMap(carved(width_m + 0.4, depth_m + 0.4, [(0.2, 0.2, 0.2 + width_m, 0.2 + depth_m)]))


def default_maps() -> dict[str, FlatMap]:
    return {"flat/train/0": pillar_hall(0), "flat/val/0": two_rooms(), "flat/val/1": l_corridor()}


# ----------------------------------------------------------------------------- the scene


@dataclass
class FlatScene:
    scene_id: str
    labels: np.ndarray  # (H, W) int32: 0 floor, WALL, or object id
    heights: np.ndarray  # label -> prism height, indexed by label + 1 (index 0 = WALL)
    categories: list[str]  # object id k -> categories[k - 1]
    origin: tuple[float, float]
    cell: float
    navgrid: NavigableGrid
    objects: list[SceneObject]
    kinematics: Kinematics


def _box_cells(box: Box, origin: tuple[float, float], cell: float) -> tuple[slice, slice]:
    (cx, cy), (sx, sy, _) = box.center, box.size
    c0, c1 = round((cx - sx / 2 - origin[0]) / cell), round((cx + sx / 2 - origin[0]) / cell)
    r0, r1 = round((cy - sy / 2 - origin[1]) / cell), round((cy + sy / 2 - origin[1]) / cell)
    return slice(r0, r1), slice(c0, c1)


def _line_of_sight(labels: np.ndarray, origin: tuple[float, float], cell: float, a: np.ndarray,
                   b: np.ndarray, target: int) -> bool:
    """Whether the segment a -> b crosses only floor cells and cells of object ``target``."""
    n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / (cell / 2))) + 1)
    pts = a[None, :] + np.linspace(0.0, 1.0, n)[:, None] * (b - a)[None, :]
    col = np.floor((pts[:, 0] - origin[0]) / cell).astype(np.int64)
    row = np.floor((pts[:, 1] - origin[1]) / cell).astype(np.int64)
    lab = labels[np.clip(row, 0, labels.shape[0] - 1), np.clip(col, 0, labels.shape[1] - 1)]
    return bool(np.all((lab == 0) | (lab == target)))


def build_scene(scene_id: str, fmap: FlatMap, config: SimConfig) -> FlatScene:
    labels = np.where(fmap.walls, WALL, 0).astype(np.int32)
    heights = [WALL_HEIGHT, 0.0]
    for k, box in enumerate(fmap.boxes, start=1):
        labels[_box_cells(box, fmap.origin, fmap.cell)] = k
        heights.append(box.size[2])
    occupied = labels != 0
    clearance = ndimage.distance_transform_edt(~occupied) * fmap.cell
    # a cell centre is navigable when the agent's disc fits: clear of every occupied cell
    free = clearance > config.agent.radius + fmap.cell / 2
    navgrid = NavigableGrid(free, fmap.origin, fmap.cell)
    free_pts = navgrid.free_points()
    objects = []
    for k, box in enumerate(fmap.boxes, start=1):
        (cx, cy), (sx, sy, sz) = box.center, box.size
        center = np.array([cx, cy, sz / 2])
        gap = np.maximum(np.abs(free_pts - center[:2]) - np.array([sx / 2, sy / 2]), 0.0)
        near = free_pts[np.hypot(gap[:, 0], gap[:, 1]) <= config.episodes.view_point_radius]
        vps = np.array([p for p in near if _line_of_sight(labels, fmap.origin, fmap.cell, p, center[:2], k)])
        vps = vps.reshape(-1, 2)
        cap = config.episodes.max_view_points_per_object
        if len(vps) > cap:
            vps = vps[np.linspace(0, len(vps) - 1, cap).round().astype(np.int64)]
        hx, hy = sx / 2, sy / 2
        footprint = np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])
        objects.append(SceneObject(k, box.category, center, np.array([sx, sy, sz]), 0.0, "flat",
                                   footprint=footprint, view_points=vps))
    return FlatScene(scene_id, labels, np.array(heights), [b.category for b in fmap.boxes], fmap.origin,
                     fmap.cell, navgrid, objects, Kinematics(navgrid, config.agent))


# ----------------------------------------------------------------------------- rendering


def raycast(scene: FlatScene, intrinsics: CameraIntrinsics, camera_height: float,
            pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rgb, z-depth, instance) seen from ``pose``: one exact grid traversal per column."""
    width, height = intrinsics.width, intrinsics.height
    lat = (np.arange(width) + 0.5 - intrinsics.cx) / intrinsics.fx  # (W,) right positive
    theta = np.arctan(-lat)  # left positive
    phi = pose.yaw + theta
    dx, dy = np.cos(phi), np.sin(phi)
    labels, cell, (ox, oy) = scene.labels, scene.cell, scene.origin
    gh, gw = labels.shape
    # Every crossing of a grid line along each column's horizontal ray (t = horizontal metres).
    xs = ox + np.arange(gw + 1) * cell
    ys = oy + np.arange(gh + 1) * cell
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = (xs[None, :] - pose.x) / dx[:, None]
        ty = (ys[None, :] - pose.y) / dy[:, None]
    t = np.concatenate([np.zeros((width, 1)), tx, ty], axis=1)
    t = np.where(np.isfinite(t) & (t >= 0.0), t, np.inf)
    t.sort(axis=1)
    t0, t1 = t[:, :-1], t[:, 1:]
    seg = np.isfinite(t1) & (t1 > t0)
    mid = np.where(seg, 0.5 * (t0 + t1), 0.0)
    col = np.floor((pose.x + mid * dx[:, None] - ox) / cell).astype(np.int64)
    row = np.floor((pose.y + mid * dy[:, None] - oy) / cell).astype(np.int64)
    inside = seg & (row >= 0) & (row < gh) & (col >= 0) & (col < gw)
    lab = np.zeros(t0.shape, dtype=np.int32)
    lab[inside] = labels[row[inside], col[inside]]
    # Prisms met before the first wall: the first wall, and each object's [enter, exit] run.
    is_wall = lab == WALL
    first_wall = np.where(is_wall.any(axis=1), np.argmax(is_wall, axis=1), t0.shape[1])
    before = np.arange(t0.shape[1])[None, :] <= first_wall[:, None]
    ids = [WALL, *range(1, len(scene.categories) + 1)]
    enter = np.full((width, len(ids)), np.inf)
    leave = np.full((width, len(ids)), -np.inf)
    for j, k in enumerate(ids):
        m = (lab == k) & before
        enter[:, j] = np.where(m, t0, np.inf).min(axis=1)
        leave[:, j] = np.where(m, t1, -np.inf).max(axis=1)
    prism_h = scene.heights[np.array(ids) + 1]  # (P,)
    # Per pixel: horizontal range where its ray is inside each prism's height band [0, hp].
    slope = (np.arange(height) + 0.5 - intrinsics.cy) / intrinsics.fy  # (H,) down positive
    tan = slope[:, None] / np.sqrt(1.0 + lat * lat)[None, :]  # (H, W) descent per horizontal metre
    tan3 = tan[:, :, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(tan3 > 0, (camera_height - prism_h) / tan3, 0.0)  # height <= hp from here
        hi = np.where(tan3 > 0, camera_height / tan3,  # height >= 0 until here
                      np.where(tan3 < 0, (prism_h - camera_height) / -tan3,
                               np.where(prism_h >= camera_height, np.inf, -np.inf)))
    lo = np.maximum(lo, 0.0)
    r_hit = np.maximum(enter[None, :, :], lo)
    ok = r_hit <= np.minimum(leave[None, :, :], hi)
    r_hit = np.where(ok, r_hit, np.inf)
    which = np.argmin(r_hit, axis=2)  # (H, W)
    r_obj = np.take_along_axis(r_hit, which[:, :, None], axis=2)[:, :, 0]
    with np.errstate(divide="ignore"):
        r_floor = np.where(tan > 0, camera_height / np.where(tan > 0, tan, 1.0), np.inf)
    hit_floor = r_floor <= r_obj
    r = np.where(hit_floor, r_floor, r_obj)
    hit = np.isfinite(r)
    depth = np.where(hit, r / np.sqrt(1.0 + lat * lat)[None, :], 0.0).astype(np.float32)
    hit_id = np.where(hit_floor | ~hit, 0, np.array(ids)[which])
    instance = np.where(hit_id > 0, hit_id, 0).astype(np.int32)
    palette = np.stack([FLOOR_RGB, WALL_RGB] + [np.array(CATEGORY_RGB.get(c, (255, 0, 255)), dtype=np.float32)
                                                for c in scene.categories])
    colour_idx = np.where(hit_id == WALL, 1, np.where(hit_id > 0, hit_id + 1, 0))
    shade = np.where(hit, 1.0 / (1.0 + 0.08 * depth), 0.0)[:, :, None]
    rgb = np.clip(palette[colour_idx] * shade, 0, 255).astype(np.uint8)
    return rgb, depth, instance


# ----------------------------------------------------------------------------- the simulator


class FlatWorldSimulator:
    """A :class:`~compassnav.sim.protocol.Simulator` over flat floors and occupancy maps."""

    def __init__(self, config: SimConfig | None = None, maps: Mapping[str, FlatMap] | None = None) -> None:
        self.config = config or SimConfig(profile="habitat-objectnav")
        if self.config.camera.pitch_rad != 0.0:
            raise ValueError("the flat world renders a level camera only: use profile 'habitat-objectnav' "
                             f"or camera.pitch_rad=0 (got {self.config.camera.pitch_rad})")
        self._intrinsics = self.config.camera.intrinsics()
        self._maps = dict(maps) if maps is not None else default_maps()
        self._built: dict[str, FlatScene] = {}
        self._scene: FlatScene | None = None
        self._fields = DistanceFieldCache()
        self._pose = Pose(0.0, 0.0, 0.0)
        self.renders = 0  # frames rendered (the tests count them)

    # -- the camera and the task
    @property
    def camera(self) -> Camera:
        return Camera(self._intrinsics, self.config.camera.height_m, 0.0)

    @property
    def success_distance(self) -> float:
        return self.config.success_distance

    def scenes(self, split: str) -> Sequence[str]:
        ids = [s for s in self._maps if s.split("/")[1] == split]
        if not ids:
            raise ValueError(f"unknown split {split!r} for the flat world")
        return sorted(ids, key=lambda s: int(s.split("/")[2]))

    # -- the loaded scene
    def _loaded(self) -> FlatScene:
        if self._scene is None:
            raise RuntimeError("no scene loaded: call load_scene(), reset() or reset_to() first")
        return self._scene

    @property
    def scene_id(self) -> str:
        return self._scene.scene_id if self._scene is not None else ""

    @property
    def objects(self) -> list[SceneObject]:
        return self._loaded().objects

    @property
    def navgrid(self) -> NavigableGrid:
        return self._loaded().navgrid

    @property
    def kinematics(self) -> Kinematics:
        return self._loaded().kinematics

    @property
    def pose(self) -> Pose:
        return self._pose

    def load_scene(self, scene_id: str) -> None:
        if scene_id not in self._maps:
            raise ValueError(f"unknown flat-world scene {scene_id!r}")
        if scene_id not in self._built:
            self._built[scene_id] = build_scene(scene_id, self._maps[scene_id], self.config)
        self._scene = self._built[scene_id]

    # -- gym-like API
    def reset(self, episode: Episode) -> Observation:
        return self.reset_to(episode.scene_id, episode.start)

    def reset_to(self, scene_id: str, pose: Pose) -> Observation:
        if scene_id != self.scene_id:
            self.load_scene(scene_id)
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise ValueError(f"pose {pose} has non-finite values")
        if not bool(self.navgrid.is_navigable(np.array([[pose.x, pose.y]]))[0]):
            raise ValueError(f"pose ({pose.x:.3f}, {pose.y:.3f}) is not navigable in {scene_id}")
        self._pose = pose
        return self.observe()

    def step(self, action: PrimitiveAction) -> StepResult:
        self._pose, collided, moved = self.kinematics.step(self._pose, PrimitiveAction(action))
        return StepResult(self.observe(), collided=collided, moved=moved)

    def observe(self) -> Observation:
        return self.render_at(self._pose)

    def render_at(self, pose: Pose) -> Observation:
        rgb, depth, instance = raycast(self._loaded(), self._intrinsics, self.config.camera.height_m, pose)
        self.renders += 1
        return Observation(rgb=rgb, depth=depth, instance=instance, pose=pose)

    def geodesic_distance(self, points: np.ndarray, goal_points: np.ndarray) -> np.ndarray:
        field_ = self._fields.get(self.navgrid, np.asarray(goal_points, dtype=np.float64))
        return field_.lookup(np.asarray(points, dtype=np.float64))

    def render_info(self) -> dict[str, str]:
        return {"renderer": "flatworld-raycast"}

    def close(self) -> None:
        self._scene = None
