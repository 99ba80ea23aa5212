"""One seeded procedural house: floor plan, furniture, grids, goal view points and mesh.

``generate_house(seed)`` is a pure function of its arguments: the seed feeds three
independent numpy streams (layout, furniture, appearance), so e.g. changing a colour
palette never moves a wall, and the same seed gives a bit-identical mesh
(``house.mesh.digest()``). The navigable grid is the free space (walls, furniture and
the outside rasterised at ``grid_cell``) eroded by the agent radius, reduced to its
largest 4-connected component: the agent can never stand anywhere else. Goal objects
that no navigable cell can see from within ``view_point_radius`` are removed, so every
goal instance is reachable as an ObjectNav target.

``config.furniture`` picks what the pieces show: the procedural primitives, or models from
the installed Sweet Home 3D catalogs (``catalog_furniture``: each piece sized as its
model, so the same checks hold); :attr:`House.models` lists the models a house shows,
for attribution. Every piece, a catalog model or a primitive, blocks the cells its
geometry between ``step_height`` and the agent's height (its camera's) projects onto, and
an opaque one the sight grid where its geometry at camera height lies (``footprint``),
not its box: a round pot blocks its round shape, a TV on a stand its screen and foot. So
the grids are those a mesh import of the exported house rebuilds (the glb backend).

The primitives' shapes draw on the appearance stream (a plant's leaves, a toilet's lid),
in the mesh's order: the grids replay that stream over the pieces kept
(:func:`piece_parts`), so what blocks is what is drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from compassnav.sim.assets.flatten import to_scene_mesh
from compassnav.sim.assets.library import AssetLibrary
from compassnav.sim.assets.source import furniture_library
from compassnav.sim.config import HouseConfig, SimConfig
from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.catalog_furniture import CatalogSizer
from compassnav.sim.procedural.footprint import (
    SIGHT_HALF_BAND,
    STEP_HEIGHT,
    band_polygons,
    model_triangles,
    occupied_cells,
    place_triangles,
)
from compassnav.sim.procedural.furniture import Placed, place_furniture, primitive_size
from compassnav.sim.procedural.layout import (
    DOOR_HEIGHT,
    Door,
    Layout,
    Room,
    WallSegment,
    generate_layout,
)
from compassnav.sim.procedural.models import build_model
from compassnav.sim.procedural.openings import (
    Opening,
    cut_walls,
    opening_mesh,
    place_openings,
    solid_walls,
)
from compassnav.sim.procedural.primitives import PartList, box, rect_xy, tri_normals
from compassnav.sim.procedural.viewpoints import view_points
from compassnav.sim.types import GOAL_CATEGORIES, SceneObject

MAX_SEED = 2**63 - 1
GRID_MARGIN = 0.5  # metres of (blocked) outside around the footprint
_SIM_DEFAULTS = SimConfig()
"""The simulator's defaults (``sim/config.py``), the one source of the values below."""

FLOORS: dict[str, tuple[int, tuple[tuple[int, int, int], ...]]] = {
    "living_room": (Material.WOOD_FLOOR, ((150, 110, 70), (175, 135, 90), (120, 85, 55))),
    "dining_room": (Material.WOOD_FLOOR, ((160, 120, 80), (135, 95, 60))),
    "hallway": (Material.WOOD_FLOOR, ((170, 130, 85), (140, 100, 65))),
    "office": (Material.CARPET, ((110, 110, 115), (95, 105, 120), (130, 120, 105))),
    "bedroom": (Material.CARPET, ((190, 175, 150), (150, 150, 160), (170, 140, 130))),
    "kitchen": (Material.TILE, ((210, 210, 205), (180, 175, 165), (200, 205, 210))),
    "bathroom": (Material.TILE, ((220, 225, 230), (190, 210, 215), (230, 225, 215))),
}
WALL_TINTS: tuple[tuple[int, int, int], ...] = (
    (235, 232, 225), (225, 215, 195), (205, 220, 225), (220, 205, 200), (210, 225, 205), (240, 235, 210),
)
EXTERIOR_WALL = (190, 185, 175)
CEILING = (245, 245, 242)
TINT_JITTER = 8


@dataclass
class House:
    """Everything a simulator needs about one house."""

    seed: int
    config: HouseConfig
    rooms: list[Room]
    doors: list[Door]
    walls: list[WallSegment]
    objects: list[SceneObject]
    mesh: SceneMesh
    navgrid: NavigableGrid
    obstacles: np.ndarray  # (H, W) bool, same frame as navgrid: walls, furniture, outside
    sight: np.ndarray  # (H, W) int32: 0 see-through, -1 wall/outside, id of an opaque object
    bounds: tuple[float, float, float, float]  # (x0, y0, x1, y1) of the footprint
    placed: list[Placed] = field(default_factory=list, repr=False)
    models: tuple[str, ...] = ()  # catalog model ids shown (sorted, once each; doors and windows too): for attribution
    primitive_pieces: int = 0  # pieces of a catalog-furnished house left as primitives (no model fits)
    openings: list[Opening] = field(default_factory=list, repr=False)  # catalog doors and windows in the walls

    def room_at(self, x: float, y: float) -> Room | None:
        return next((r for r in self.rooms if r.contains(x, y)), None)

    def objects_of(self, category: str) -> list[SceneObject]:
        return [o for o in self.objects if o.category == category]

    def goal_view_points(self, category: str) -> np.ndarray:
        """(N, 2) view points of every instance of ``category`` (an ObjectNav goal set)."""
        if category not in GOAL_CATEGORIES:
            raise ValueError(f"unknown goal category {category!r}; expected one of {list(GOAL_CATEGORIES)}")
        pts = [o.view_points for o in self.objects_of(category)]
        return np.concatenate(pts) if pts else np.zeros((0, 2))


def _check_inputs(seed: object, config: object, grid_cell: float, agent_radius: float, view_point_radius: float, max_view_points: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"house seed must be an integer, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"house seed {seed} out of range (0..2**63-1)")
    if not isinstance(config, HouseConfig):
        raise ValueError(f"config must be a HouseConfig, got {type(config).__name__}")
    if config.min_rooms > config.max_rooms:
        raise ValueError(f"house.min_rooms={config.min_rooms} exceeds house.max_rooms={config.max_rooms}")
    if not 0.005 < grid_cell <= 0.5:
        raise ValueError(f"grid_cell={grid_cell} out of range (0.005, 0.5]")
    if not 0.0 < agent_radius < (config.door_width / 2 - grid_cell):
        raise ValueError(f"agent_radius={agent_radius} must be positive and fit through a {config.door_width} m door")
    if not view_point_radius > 0.0:
        raise ValueError(f"view_point_radius={view_point_radius} must be positive")
    if max_view_points < 1:
        raise ValueError(f"max_view_points={max_view_points} must be at least 1")
    return int(seed)


def _paint(grid: np.ndarray, box_xy: tuple[float, float, float, float], origin: tuple[float, float], cell: float, value: object) -> None:
    """Set the cells whose centres lie inside the box."""
    j0 = max(int(math.ceil((box_xy[0] - origin[0]) / cell - 0.5)), 0)
    j1 = int(math.floor((box_xy[2] - origin[0]) / cell - 0.5)) + 1
    i0 = max(int(math.ceil((box_xy[1] - origin[1]) / cell - 0.5)), 0)
    i1 = int(math.floor((box_xy[3] - origin[1]) / cell - 0.5)) + 1
    if j1 > j0 and i1 > i0:
        grid[i0:i1, j0:j1] = value


def grid_frame(layout: Layout, cell: float) -> tuple[tuple[float, float], tuple[int, int]]:
    """(origin, shape) of a layout's grids: its footprint with ``GRID_MARGIN`` around."""
    fx0, fy0, fx1, fy1 = layout.footprint
    origin = (fx0 - GRID_MARGIN, fy0 - GRID_MARGIN)
    shape = (int(math.ceil((fy1 - fy0 + 2 * GRID_MARGIN) / cell)), int(math.ceil((fx1 - fx0 + 2 * GRID_MARGIN) / cell)))
    return origin, shape


Patch = tuple[int, int, np.ndarray]  # (row, col, mask): a mask whose corner cell is (row, col)


@dataclass(frozen=True)
class PieceCells:
    """Where a piece stands on the grids (``footprint``'s rule): the cells its geometry
    between the step height and the agent's height occupies, the cells its geometry at
    camera height covers (an opaque piece's, else None), and its geometry's floor box
    (x0, y0, x1, y1), what its view points are measured from (a mesh import sees that box,
    not the nominal one a primitive's shape may not fill)."""

    blocks: Patch
    sight: Patch | None = None
    box: tuple[float, float, float, float] | None = None


def piece_cells(p: Placed, library: AssetLibrary, origin: tuple[float, float], shape: tuple[int, int], cell: float,
                agent_height: float, camera_height: float, step_height: float = STEP_HEIGHT) -> PieceCells:
    """The cells catalog piece ``p`` (``p.model`` set) occupies on grids of this frame."""
    tris = place_triangles(_triangles(library, p.model), p.x, p.y, p.yaw, p.elevation, p.scale)  # type: ignore[arg-type]
    return triangle_cells(tris, p, origin, shape, cell, agent_height, camera_height, step_height)


def primitive_cells(p: Placed, parts: PartList, origin: tuple[float, float], shape: tuple[int, int], cell: float,
                    agent_height: float, camera_height: float, step_height: float = STEP_HEIGHT) -> PieceCells:
    """The cells primitive piece ``p`` occupies, its geometry ``parts`` placed as its mesh is."""
    tris = place_triangles(np.concatenate(parts.tris), p.x, p.y, p.yaw, 0.0, 1.0) if parts.tris else np.zeros((0, 3, 3))
    return triangle_cells(tris, p, origin, shape, cell, agent_height, camera_height, step_height)


def triangle_cells(tris: np.ndarray, p: Placed, origin: tuple[float, float], shape: tuple[int, int], cell: float,
                   agent_height: float, camera_height: float, step_height: float = STEP_HEIGHT) -> PieceCells:
    """The cells piece ``p``'s placed triangles ``tris`` occupy (``footprint``'s rule)."""
    blocks = occupied_cells(band_polygons(tris, step_height, agent_height), origin, cell, shape)
    band = band_polygons(tris, camera_height - SIGHT_HALF_BAND, camera_height + SIGHT_HALF_BAND)
    sight = occupied_cells(band, origin, cell, shape) if band else None
    lo, hi = tris.reshape(-1, 3).min(axis=0), tris.reshape(-1, 3).max(axis=0)
    box = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])) if len(tris) else p.box
    return PieceCells(blocks, sight, box)


def _triangles(library: AssetLibrary, model: str) -> np.ndarray:
    """The model's triangles in its own frame, made once per library."""
    return library.derived(("triangles", model), lambda: model_triangles(library.mesh(model)))


def piece_parts(layout: Layout, config: HouseConfig, placed: list[Placed], look_ss: np.random.SeedSequence,
                openings: list[Opening] | None = None) -> tuple[SceneMesh, list[PartList | None]]:  # fmt: skip
    """The structure's mesh (its walls cut around ``openings``) and each primitive piece's
    geometry (None for a catalog model), drawn from the appearance stream in the mesh's
    order: the same every time for the same pieces, so the grids can be built from what
    the mesh will show."""
    look = np.random.default_rng(look_ss)
    structure = structure_mesh(layout, config, look, openings or [])
    return structure, [build_model(p.spec.model, look, p.size) if p.model is None else None for p in placed]


def _paint_patch(grid: np.ndarray, patch: Patch, value: object, keep: np.ndarray | None = None) -> None:
    r0, c0, mask = patch
    view = grid[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]]
    view[mask if keep is None else mask & ~keep[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]]] = value


def build_grids(layout: Layout, placed: list[Placed], cell: float, agent_radius: float, camera_height: float = _SIM_DEFAULTS.camera.height_m,
                cells: list[PieceCells | None] | None = None) -> tuple[NavigableGrid, np.ndarray, np.ndarray]:
    """(navigable grid, obstacle grid, sight grid) for a layout and its furniture.

    A piece with ``cells[k]`` (its geometry's, :func:`piece_cells`, :func:`primitive_cells`)
    blocks those cells; one without (``cells`` None: the furniture as boxes) blocks the
    cells whose centres lie in its box, and an opaque one taller than the camera its box on
    the sight grid."""
    origin, shape = grid_frame(layout, cell)
    sight = np.full(shape, -1, dtype=np.int32)
    _paint(sight, layout.footprint, origin, cell, 0)
    for w in layout.walls:
        _paint(sight, w.box, origin, cell, -1)
    obstacles = sight != 0
    walls = obstacles.copy() if cells is not None else None
    for k, p in enumerate(placed):
        shaped = None if cells is None else cells[k]
        if shaped is not None:
            _paint_patch(obstacles, shaped.blocks, True)
            if shaped.sight is not None:
                _paint_patch(sight, shaped.sight, k + 1, keep=walls)
            continue
        _paint(obstacles, p.box, origin, cell, True)
        if p.spec.blocks_sight and p.top > camera_height:
            _paint(sight, p.box, origin, cell, k + 1)
    clearance = ndimage.distance_transform_edt(~obstacles) * cell - cell / 2
    free = clearance >= agent_radius
    labels, n = ndimage.label(free)
    if n > 1:
        counts = np.bincount(labels.ravel())
        counts[0] = 0
        free = labels == int(np.argmax(counts))
    return NavigableGrid(free=free, origin=origin, cell_size=cell), obstacles, sight


def _scene_object(p: Placed, obj_id: int, room_kind: str, vps: np.ndarray) -> SceneObject:
    hx, hy = p.half_extents
    return SceneObject(
        id=obj_id,
        category=p.category,
        center=np.array([p.x, p.y, p.elevation + p.size[2] / 2]),
        size=np.array(p.size, dtype=np.float64),
        yaw=p.yaw,
        room=room_kind,
        footprint=p.corners(),
        view_points=vps,
    )


def _wall_parts(parts: PartList, w: WallSegment, z0: float, z1: float, tints: list[np.ndarray]) -> None:
    """A wall box whose two long faces take the tint of the room they face."""
    x0, y0, x1, y1 = w.box
    tris = box(((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), (x1 - x0, y1 - y0, z1 - z0))
    n = tri_normals(tris)
    k = 1 if w.axis == "x" else 0  # the long faces point along y for an x-axis wall
    neg, pos = n[:, k] < -1e-9, n[:, k] > 1e-9
    ends = (np.abs(n[:, 2]) < 1e-9) & ~neg & ~pos
    for mask, room in ((neg, w.room_neg), (pos, w.room_pos)):
        parts.add(tris[mask], tints[room] if room >= 0 else EXTERIOR_WALL, Material.PLASTER)
    parts.add(tris[ends], EXTERIOR_WALL, Material.PLASTER)
    if z0 > 0:  # lintel: its underside is visible through the door
        parts.add(tris[n[:, 2] < -1e-9], CEILING, Material.PLASTER)


def structure_mesh(layout: Layout, config: HouseConfig, rng: np.random.Generator,
                   openings: list[Opening] | None = None) -> SceneMesh:  # fmt: skip
    """Floors (material by room kind), per-room tinted plaster walls (cut around
    ``openings``: the door and window models are added by the caller), lintels, ceilings."""
    parts = PartList()
    tints = []
    for room in layout.rooms:
        material, colors = FLOORS[room.kind]
        base = np.array(colors[int(rng.integers(len(colors)))], dtype=np.float64)
        parts.add(rect_xy(room.x0, room.y0, room.x1, room.y1, 0.0, up=True), base + rng.integers(-TINT_JITTER, TINT_JITTER + 1, 3), material)
        parts.add(rect_xy(room.x0, room.y0, room.x1, room.y1, config.wall_height, up=False), CEILING, Material.PLASTER)
        tint = np.array(WALL_TINTS[int(rng.integers(len(WALL_TINTS)))], dtype=np.float64)
        tints.append(tint + rng.integers(-TINT_JITTER, TINT_JITTER + 1, 3))
    for piece, z0, z1 in cut_walls(layout.walls, openings or [], config.wall_height):
        _wall_parts(parts, piece, z0, z1, tints)
    for w in layout.lintels:
        _wall_parts(parts, w, min(DOOR_HEIGHT, config.wall_height - 0.05), config.wall_height, tints)
    return parts.to_mesh(0)


def generate_house(
    seed: int,
    config: HouseConfig | None = None,
    grid_cell: float = _SIM_DEFAULTS.grid_cell,
    agent_radius: float = _SIM_DEFAULTS.agent.radius,
    view_point_radius: float = _SIM_DEFAULTS.episodes.view_point_radius,
    max_view_points: int = _SIM_DEFAULTS.episodes.max_view_points_per_object,
    camera_height: float = _SIM_DEFAULTS.camera.height_m,
    build_mesh: bool = True,
    step_height: float = STEP_HEIGHT,
) -> House:
    """Generate house ``seed`` (0 <= seed < 2**63). Raises ValueError naming a bad input.

    ``build_mesh=False`` skips the triangle mesh (grids and objects only; ``mesh`` is
    empty), for tools that only need the floor plan. ``step_height``: what a piece's
    geometry must rise above to block (the band's top is ``camera_height``, the
    agent's height).
    """
    config = HouseConfig() if config is None else config
    seed = _check_inputs(seed, config, grid_cell, agent_radius, view_point_radius, max_view_points)
    # a fourth stream for the openings: spawn(4)'s first three are spawn(3)'s
    layout_ss, furniture_ss, look_ss, openings_ss = np.random.SeedSequence(seed).spawn(4)
    layout = generate_layout(np.random.default_rng(layout_ss), config)
    library = furniture_library(config.furniture, config.model_triangles)
    sizer = primitive_size if library is None else CatalogSizer(library)
    placed = place_furniture(np.random.default_rng(furniture_ss), layout, config.wall_thickness, agent_radius, grid_cell, sizer)
    # before goals nobody can see are dropped: fewer pieces only free more wall
    openings = [] if library is None or not config.openings else place_openings(np.random.default_rng(openings_ss), layout, placed, library, config.wall_height)
    origin, shape = grid_frame(layout, grid_cell)
    catalog = [None if p.model is None or library is None else
               piece_cells(p, library, origin, shape, grid_cell, camera_height, camera_height, step_height)
               for p in placed]  # fmt: skip
    while True:
        structure, parts = piece_parts(layout, config, placed, look_ss, openings)
        cells: list[PieceCells | None] = [
            c if q is None else primitive_cells(p, q, origin, shape, grid_cell, camera_height, camera_height, step_height)
            for p, c, q in zip(placed, catalog, parts, strict=True)]  # fmt: skip
        navgrid, obstacles, sight = build_grids(layout, placed, grid_cell, agent_radius, camera_height, cells)
        vps = []
        for k, p in enumerate(placed):
            if p.category in GOAL_CATEGORIES:
                box = cells[k].box or p.box  # type: ignore[union-attr]
                vps.append(view_points(box, k + 1, navgrid.free, sight, navgrid.origin, grid_cell, view_point_radius, max_view_points))
            else:
                vps.append(np.zeros((0, 2)))
        unseen = [k for k, p in enumerate(placed) if p.category in GOAL_CATEGORIES and len(vps[k]) == 0]
        if not unseen:
            break
        placed = [p for k, p in enumerate(placed) if k not in set(unseen)]
        catalog = [c for k, c in enumerate(catalog) if k not in set(unseen)]
    objects = [_scene_object(p, k + 1, layout.rooms[p.room].kind, vps[k]) for k, p in enumerate(placed)]
    mesh = SceneMesh.empty()
    if build_mesh:
        meshes = [structure, *(opening_mesh(o, layout.walls[o.wall], library) for o in openings)]  # type: ignore[arg-type]
        for obj, p, q in zip(objects, placed, parts, strict=True):
            meshes.append(_piece_mesh(p, obj.id, library, q))
        mesh = SceneMesh.concatenate(meshes)
        mesh.occluders = solid_walls(layout.walls, openings, config.wall_height)
    return House(
        seed=seed, config=config, rooms=layout.rooms, doors=layout.doors, walls=layout.walls,
        objects=objects, mesh=mesh, navgrid=navgrid, obstacles=obstacles, sight=sight,
        bounds=layout.footprint, placed=placed,
        models=tuple(sorted({p.model for p in placed if p.model} | {o.model for o in openings})),
        primitive_pieces=0 if library is None else sum(p.model is None for p in placed), openings=openings,
    )


def _piece_mesh(p: Placed, instance: int, library: AssetLibrary | None, parts: PartList | None) -> SceneMesh:
    """The piece's catalog model at its scale and elevation, or its primitive's ``parts``."""
    if parts is not None:
        return parts.to_mesh(instance, p.yaw, (p.x, p.y, 0.0))
    return to_scene_mesh(library.mesh(p.model), instance, p.x, p.y, p.yaw, p.elevation, p.scale)  # type: ignore[union-attr, arg-type]
