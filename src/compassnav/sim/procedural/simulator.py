"""``ProceduralSimulator``: the embedded default backend of the ``Simulator`` protocol.

It glues the seeded house generator, a renderer (moderngl EGL, or embree ray casting),
the agent kinematics and geodesic distance fields. Houses are generated on demand from
the scene id and cached, so an evaluation that revisits a scene pays for it once.
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from functools import partial

import numpy as np

from compassnav.sim.config import SimConfig
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.house import House, generate_house
from compassnav.sim.procedural.render_gl import GLRenderer
from compassnav.sim.procedural.renderer import make_renderer, render_info
from compassnav.sim.procedural.scenes import SplitScenes, house_seed, parse_scene_id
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

HOUSE_CACHE_SIZE = 4  # houses kept in memory per simulator (each ~1-5 MB of mesh + grids)


def _instance_ids(renderer: GLRenderer, generation: int, pose: Pose) -> np.ndarray:
    """The deferred ids of a frame: its renderer must still draw its scene (same mesh generation)."""
    if renderer.closed or renderer.generation != generation:
        raise RuntimeError(
            "the instance ids of this observation were not read before its scene was unloaded "
            "(they are rendered on first read): read obs.instance before loading another scene"
        )
    return renderer.render_instance(pose)


def build_house(scene_id: str, config: SimConfig, build_mesh: bool = True) -> House:
    """The house behind a ``procedural/<split>/<index>`` scene id, built with ``config``'s
    grid, agent, view-point and camera settings (``build_mesh=False``: floor plan only)."""
    split, index = parse_scene_id(scene_id)
    return generate_house(
        house_seed(split, index),
        config.house,
        grid_cell=config.grid_cell,
        agent_radius=config.agent.radius,
        view_point_radius=config.episodes.view_point_radius,
        max_view_points=config.episodes.max_view_points_per_object,
        camera_height=config.camera.height_m,
        build_mesh=build_mesh,
    )


class ProceduralSimulator:
    """A :class:`~compassnav.sim.protocol.Simulator` over seeded procedural houses."""

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = config or SimConfig()
        self._camera = self.config.camera.camera()
        self._houses: OrderedDict[str, House] = OrderedDict()
        self._house: House | None = None
        self._scene_id = ""
        self._renderer = None
        self._kinematics: Kinematics | None = None
        self._fields = DistanceFieldCache()
        self._pose = Pose(0.0, 0.0, 0.0)
        self._last_frame: weakref.ref[DeferredObservation] | None = None  # whether its ids were read picks the next pass

    # ----------------------------------------------------------------- scene state
    @property
    def camera(self) -> Camera:
        return self._camera

    @property
    def scene_id(self) -> str:
        return self._scene_id

    @property
    def house(self) -> House:
        if self._house is None:
            raise RuntimeError("no scene loaded: call reset() or reset_to() first")
        return self._house

    @property
    def objects(self) -> list[SceneObject]:
        return self.house.objects

    @property
    def navgrid(self) -> NavigableGrid:
        return self.house.navgrid

    @property
    def pose(self) -> Pose:
        return self._pose

    @property
    def kinematics(self) -> Kinematics:
        """The grid kinematics the agent moves by in the loaded scene: ``step`` is exactly
        ``kinematics.step``, so callers may predict or replay primitives on it without rendering."""
        if self._kinematics is None:
            raise RuntimeError("no scene loaded: call load_scene(), reset() or reset_to() first")
        return self._kinematics

    @property
    def success_distance(self) -> float:
        return self.config.success_distance

    def scenes(self, split: str) -> Sequence[str]:
        return SplitScenes(split)

    def load_scene(self, scene_id: str) -> None:
        """Load the house (and its renderer) without placing the agent."""
        self._load_scene(scene_id)

    def render_info(self) -> dict[str, str]:
        if self._renderer is None:
            raise RuntimeError("no scene loaded: the renderer is chosen when the first scene loads")
        return render_info(self._renderer)

    def load_house(self, scene_id: str) -> House:
        """Generate (or fetch from the cache) the house behind ``scene_id``."""
        if scene_id in self._houses:
            self._houses.move_to_end(scene_id)
            return self._houses[scene_id]
        house = build_house(scene_id, self.config)
        self._houses[scene_id] = house
        while len(self._houses) > HOUSE_CACHE_SIZE:
            self._houses.popitem(last=False)
        return house

    def scene_models(self, scene_id: str) -> tuple[str, ...]:
        """The catalog models ``scene_id``'s house shows (for attribution), from the loaded
        house or the cache: asked right after a scene was used, it builds nothing."""
        if scene_id == self._scene_id and self._house is not None:
            return self._house.models
        return self.load_house(scene_id).models

    def _load_scene(self, scene_id: str) -> None:
        if scene_id == self._scene_id and self._house is not None:
            return
        house = self.load_house(scene_id)
        if isinstance(self._renderer, GLRenderer):
            # same camera, same context: upload the new house, keep the compiled programs
            # (a new context and its shaders cost ~80 ms a scene)
            self._renderer.set_mesh(house.mesh)
        else:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None  # a failing make_renderer must not leave a closed one behind
            self._renderer = make_renderer(house.mesh, self._camera, self.config.renderer)
        self._kinematics = Kinematics(house.navgrid, self.config.agent)
        self._house = house
        self._scene_id = scene_id

    # ----------------------------------------------------------------- gym-like API
    def reset(self, episode: Episode) -> Observation:
        return self.reset_to(episode.scene_id, episode.start)

    def reset_to(self, scene_id: str, pose: Pose) -> Observation:
        self._load_scene(scene_id)
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise ValueError(f"pose {pose} has non-finite values")
        if not bool(self.navgrid.is_navigable(np.array([[pose.x, pose.y]]))[0]):
            raise ValueError(f"pose ({pose.x:.3f}, {pose.y:.3f}) is not navigable in {scene_id}")
        self._pose = pose
        return self.observe()

    def step(self, action: PrimitiveAction) -> StepResult:
        if self._kinematics is None:
            raise RuntimeError("no scene loaded: call reset() or reset_to() first")
        action = PrimitiveAction(action)
        self._pose, collided, moved = self._kinematics.step(self._pose, action)
        return StepResult(self.observe(), collided=collided, moved=moved)

    def observe(self) -> Observation:
        return self.render_at(self._pose)

    def render_at(self, pose: Pose) -> Observation:
        renderer = self._renderer
        if renderer is None:
            raise RuntimeError("no scene loaded: call reset() or reset_to() first")
        if isinstance(renderer, GLRenderer):
            return self._render_gl(renderer, pose)
        rgb, depth, instance = renderer.render(pose)
        return Observation(rgb=rgb, depth=depth, instance=instance, pose=pose)

    def _render_gl(self, renderer: GLRenderer, pose: Pose) -> DeferredObservation:
        """A gl frame, its ids drawn as the consumer reads them: a consumer that read the last
        frame's ids (evaluation's stop input) gets them in the same pass (three targets); one
        that did not (GenData's ObjectNav decisions) gets colour + depth, the ids drawn in a pass
        of their own only if read after all (the three-target pass costs ~15% more than
        colour + depth on llvmpipe; the ids pass alone ~1/3 of a frame)."""
        last = self._last_frame() if self._last_frame is not None else None
        if last is not None and last.instance_read:
            rgb, depth, instance = renderer.render(pose)
            obs = DeferredObservation(rgb, depth, pose, instance=instance)
        else:
            rgb, depth = renderer.render_color_depth(pose)
            obs = DeferredObservation(rgb, depth, pose, partial(_instance_ids, renderer, renderer.generation, pose))
        self._last_frame = weakref.ref(obs)
        return obs

    def geodesic_distance(self, points: np.ndarray, goal_points: np.ndarray) -> np.ndarray:
        field = self._fields.get(self.navgrid, np.asarray(goal_points, dtype=np.float64))
        return field.lookup(np.asarray(points, dtype=np.float64))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> ProceduralSimulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
