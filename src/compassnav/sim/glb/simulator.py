"""``GlbSimulator``: the ``glb`` backend (``sim.backend=glb``, ``sim.scene_dir=DIR``).

Scenes are the folders ``DIR/<split>/<folder>/`` holding HM3D v0.2's three files
(:mod:`~compassnav.sim.glb.scene`); a scene id reads ``glb/<split>/<folder>``. Loading one
reads the meshes, finds its floor and grids (:mod:`~compassnav.sim.glb.navigability`), moves
the mesh so the chosen floor lies at z = 0 (the renderers put the camera ``camera.height_m``
above z = 0) and builds its objects: every instance of the txt that is not structure and owns
triangles, with its axis-aligned box; goal-category instances get view points. **One floor
per scene**: the floor level with the most area; the others are listed in
:attr:`GlbHouse.levels` and not navigable.

Rendering, kinematics, geodesics and the gym-like API are the procedural simulator's
(subclassed: only where a scene comes from differs). Every face is drawn double-sided
(``Material.TEXTURED``): scanned meshes are not closed.
"""

from __future__ import annotations

import dataclasses
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import numpy as np

from compassnav.sim.config import SimConfig
from compassnav.sim.glb.navigability import Level, Navigability, analyse, object_view_points
from compassnav.sim.glb.scene import (
    GlbScene,
    GlbSceneError,
    goal_category,
    is_structure,
    read_scene,
)
from compassnav.sim.mesh import SceneMesh
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.simulator import HOUSE_CACHE_SIZE, ProceduralSimulator
from compassnav.sim.types import GOAL_CATEGORIES, Episode, Pose, SceneObject

PREFIX = "glb"


SNAP_TOLERANCE_M = 0.25
"""How far an episode file's start may lie off the mesh-derived floor and still be moved onto
it: one forward step (the grids of two navigability builders differ by a cell or two)."""

@dataclass
class GlbHouse:
    """A loaded glb scene: what :class:`ProceduralSimulator` needs of a house, and more."""

    scene_id: str
    folder: Path
    mesh: SceneMesh
    navgrid: NavigableGrid
    objects: list[SceneObject]
    obstacles: np.ndarray
    sight: np.ndarray
    level: float  # the floor's height in the file's frame (metres, up)
    levels: list[Level] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    models: tuple[str, ...] = ()

    def goal_view_points(self, category: str) -> np.ndarray:
        pts = [o.view_points for o in self.objects if o.category == category]
        return np.concatenate(pts) if pts else np.zeros((0, 2))


def scene_id_of(split: str, folder: str) -> str:
    return f"{PREFIX}/{split}/{folder}"


def parse_scene_id(scene_id: str) -> tuple[str, str]:
    parts = scene_id.split("/")
    if len(parts) != 3 or parts[0] != PREFIX or not parts[1] or not parts[2]:
        raise ValueError(f"not a glb scene id: {scene_id!r} (expected {PREFIX}/<split>/<folder>)")
    return parts[1], parts[2]


def list_scenes(scene_dir: str | Path, split: str) -> list[str]:
    """The scene ids of ``split``: the sub-folders of ``scene_dir/split`` holding a ``.glb``, sorted."""
    root = Path(scene_dir) / split
    if not root.is_dir():
        have = sorted(p.name for p in Path(scene_dir).iterdir() if p.is_dir()) if Path(scene_dir).is_dir() else []
        raise ValueError(f"sim.scene_dir {str(scene_dir)!r} has no split {split!r} (folders: {have})")
    return [scene_id_of(split, p.name) for p in sorted(root.iterdir()) if p.is_dir() and any(p.glob("*.glb"))]


def glb_scene_for(file_scene: str, scene_dir: str | Path) -> str:
    """The glb scene id of an episode file's ``scene_id``: habitat's path of the GLB
    (``hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb``, or an export's
    ``<dataset>/<split>/<folder>/<stem>.glb``) matched by its folder, else by the GLB's stem,
    among the folders of every split of ``scene_dir``; a glb id is returned as it is."""
    if file_scene.startswith(f"{PREFIX}/"):
        return file_scene
    path = PurePosixPath(file_scene.replace("\\", "/"))
    stem = path.name.split(".", 1)[0]
    folders = [(split.name, f.name) for split in sorted(Path(scene_dir).iterdir()) if split.is_dir()
               for f in sorted(split.iterdir()) if f.is_dir()]
    for split, folder in folders:
        if folder == path.parent.name:
            return scene_id_of(split, folder)
    for split, folder in folders:
        if folder == stem or folder.endswith(f"-{stem}"):
            return scene_id_of(split, folder)
    raise ValueError(f"episode scene {file_scene!r}: no folder {path.parent.name!r} (or *-{stem}) under "
                     f"sim.scene_dir {str(scene_dir)!r}")


def _objects(scene: GlbScene, mesh: SceneMesh, nav: Navigability, config: SimConfig) -> list[SceneObject]:
    face_inst = mesh.instance[mesh.faces[:, 0]].astype(np.int64)
    order = np.argsort(face_inst, kind="stable")
    ids, starts = np.unique(face_inst[order], return_index=True)
    out = []
    for k, (ident, start) in enumerate(zip(ids.tolist(), starts.tolist(), strict=True)):
        entry = scene.entries.get(ident)
        if ident == 0 or entry is None or is_structure(entry.category):
            continue
        stop = starts[k + 1] if k + 1 < len(starts) else len(order)
        pts = mesh.positions[mesh.faces[order[start:stop]].ravel()].astype(np.float64)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        category = goal_category(entry.category) or entry.category.strip().lower()
        box = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        vps = np.zeros((0, 2))
        if category in GOAL_CATEGORIES:
            vps = object_view_points(box, ident, nav, config.episodes.view_point_radius,
                                     config.episodes.max_view_points_per_object)
        out.append(SceneObject(
            id=ident, category=category, center=(lo + hi) / 2, size=hi - lo, yaw=0.0,
            room=f"region_{entry.region}" if entry.region >= 0 else "",
            footprint=np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]),
            view_points=vps,
        ))  # fmt: skip
    return out


def load_glb_house(folder: str | Path, config: SimConfig, scene_id: str = "") -> GlbHouse:
    """Read and analyse one scene folder (module doc). GlbSceneError on unreadable files or a
    scene without navigable floor."""
    t0 = time.perf_counter()
    scene = read_scene(folder)
    raw = scene.mesh
    try:
        nav = analyse(raw.positions, raw.faces.astype(np.int64), raw.instance[raw.faces[:, 0]].astype(np.int64),
                      cell=config.grid_cell, agent_radius=config.agent.radius, agent_height=config.camera.height_m,
                      camera_height=config.camera.height_m)
    except ValueError as exc:
        raise GlbSceneError(scene.files.glb, None, str(exc)) from exc
    positions = raw.positions.copy()
    positions[:, 2] -= np.float32(nav.level)
    mesh = SceneMesh(positions, raw.normals, raw.colors, raw.instance, raw.material, raw.faces, raw.uv, raw.layer,
                     raw.textures)
    objects = _objects(scene, mesh, nav, config)
    notes = list(scene.notes)
    if len(nav.levels) > 1:
        notes.append(f"{len(nav.levels)} floor levels at {[round(lv.height, 2) for lv in nav.levels]} m: the one at "
                     f"{nav.level:.2f} m (most area) is navigable")
    return GlbHouse(scene_id or str(folder), Path(folder), mesh, nav.navgrid, objects, nav.obstacles, nav.sight,
                    nav.level, nav.levels, notes, time.perf_counter() - t0)


def scene_folder(config: SimConfig, scene_id: str) -> Path:
    if not config.scene_dir:
        raise ValueError("sim.backend=glb needs sim.scene_dir (--set sim.scene_dir=DIR)")
    split, folder = parse_scene_id(scene_id)
    return Path(config.scene_dir) / split / folder


class GlbSimulator(ProceduralSimulator):
    """A :class:`~compassnav.sim.protocol.Simulator` over the scene folders of ``sim.scene_dir``."""

    def __init__(self, config: SimConfig | None = None) -> None:
        super().__init__(config)
        if not self.config.scene_dir:
            raise ValueError("sim.backend=glb needs sim.scene_dir (--set sim.scene_dir=DIR)")
        self._houses: OrderedDict[str, GlbHouse] = OrderedDict()  # type: ignore[assignment]

    def scenes(self, split: str) -> Sequence[str]:
        return list_scenes(self.config.scene_dir, split)  # type: ignore[arg-type]

    def adopt_episode(self, episode: Episode) -> Episode:
        """An episode file's episode on this scene's floor: a start off the grid derived
        from the mesh (habitat made it on its own navmesh) moves to the nearest free cell
        within :data:`SNAP_TOLERANCE_M`, as habitat-sim's ``snap_point``; farther is an
        error naming the episode."""
        grid = self.load_house(episode.scene_id).navgrid
        start = np.array([[episode.start.x, episode.start.y]])
        if bool(grid.is_navigable(start)[0]):
            return episode
        free = grid.free_points()
        gap = np.hypot(*(free - start).T) if len(free) else np.array([np.inf])
        k = int(np.argmin(gap))
        if gap[k] > SNAP_TOLERANCE_M:
            raise ValueError(f"episode {episode.episode_id!r}: its start ({episode.start.x:.2f}, {episode.start.y:.2f}) "
                             f"is {gap[k]:.2f} m from the navigable floor of {episode.scene_id} "
                             f"(more than {SNAP_TOLERANCE_M} m)")
        x, y = free[k]
        return dataclasses.replace(episode, start=Pose(float(x), float(y), episode.start.yaw))

    def load_house(self, scene_id: str) -> GlbHouse:  # type: ignore[override]
        if scene_id in self._houses:
            self._houses.move_to_end(scene_id)
            return self._houses[scene_id]
        house = load_glb_house(scene_folder(self.config, scene_id), self.config, scene_id)
        self._houses[scene_id] = house
        while len(self._houses) > HOUSE_CACHE_SIZE:
            self._houses.popitem(last=False)
        return house

    def scene_models(self, scene_id: str) -> tuple[str, ...]:
        return ()
