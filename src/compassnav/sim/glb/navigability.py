"""Where the agent may stand in a mesh scene: the navigable grid, the sight grid and the goal
view points of a :class:`~compassnav.sim.glb.scene.GlbScene`, from the mesh alone.

1. **Downward rays.** One vertical ray per grid cell centre (``grid_cell`` apart, the grid
   frame snapped to multiples of the cell, ``GRID_MARGIN`` of blocked outside), from above
   the mesh, every hit kept (embree through trimesh when ``embreex`` is installed, else
   trimesh's pure-numpy triangle intersector). A hit's face normal says whether the ray
   enters material (an upward face) or leaves it (a downward one).
2. **Floors.** A *floor candidate* is an upward face (normal z >= ``FLOOR_NORMAL_Z``) with
   nothing above it within the agent's height. Candidate heights are clustered (gaps above
   ``step_height`` split clusters); each cluster is a floor level, its area the number of
   cells it holds. **One floor per scene:** the level with the most area is taken (the
   scene's main floor), the others are reported (:attr:`Navigability.levels`). A cell has
   floor where a horizontal face (upward, or an object's base) lies within ``step_height``
   of that level.
3. **Obstacles** (the band ``(level + step_height, level + agent_height]``, the
   procedural houses' rule in :mod:`~compassnav.sim.procedural.footprint`): a cell is blocked
   where its centre is inside a closed solid in the band (an upward hit followed below by a
   downward one: walls, furniture), or where a surface crosses its centre's vertical in the
   band (open scan meshes), or where its centre lies in a region one object's band geometry
   encloses (a wardrobe's inside: the footprint rule's filled holes) or that the band's
   geometry encloses narrower than the agent; and, where these centre rules leave a part
   out (vertical walls of an open mesh, thin legs), every cell the band's geometry touches
   that no centre-blocked cell borders. Geometry merely near a centre (on the fine lattice's
   centre sub-cell) is that last rule's, not a centre rule's, as in the footprint rule: the
   two builders then give an exported house's grid cell for cell. Cells without floor are
   blocked.
4. **Navigable grid**: free cells with clearance >= agent radius, largest 4-connected
   component (as ``build_grids``).
5. **Sight grid** at camera height (``SIGHT_HALF_BAND`` either side): -1 where the structure
   (or no floor) is (the rules of 3.), an object's id where its geometry is (the
   procedural houses' footprint rule, object by object, as they paint their pieces); **view points** by
   :func:`~compassnav.sim.procedural.viewpoints.view_points` over the instance's floor box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy import ndimage

from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.procedural.footprint import (
    SIGHT_HALF_BAND,
    STEP_HEIGHT,
    SUPERSAMPLE,
    _touched,
    band_polygons,
    enclosed_cells,
    occupied_cells,
)
from compassnav.sim.procedural.viewpoints import view_points

GRID_MARGIN = 0.5
MIN_LEVEL_AREA = 4.0  # m2: a smaller cluster (a bed's top, a landing) is not reported as a floor
FLOOR_NORMAL_Z = 0.7  # a face this level or flatter (<= ~45 deg) can be stood on
_SQUARE = np.ones((3, 3), dtype=bool)


def ray_engine() -> str:
    try:
        import embreex  # noqa: F401, PLC0415

        return "embree"
    except ImportError:
        return "triangle"


def _intersector(tm: trimesh.Trimesh):
    if ray_engine() == "embree":
        from trimesh.ray.ray_pyembree import RayMeshIntersector  # noqa: PLC0415

        return RayMeshIntersector(tm)
    return trimesh.ray.ray_triangle.RayMeshIntersector(tm)


@dataclass
class Level:
    height: float  # metres, the cluster's median floor height
    cells: int  # cells holding a floor candidate of this level


@dataclass
class Navigability:
    navgrid: NavigableGrid
    obstacles: np.ndarray  # (H, W) bool
    sight: np.ndarray  # (H, W) int32
    floor: np.ndarray  # (H, W) bool: floor of the chosen level
    level: float  # the chosen floor's height (mesh frame)
    levels: list[Level] = field(default_factory=list)
    engine: str = ""
    rays: int = 0
    hits: int = 0


def grid_frame(positions: np.ndarray, cell: float) -> tuple[tuple[float, float], tuple[int, int]]:
    """(origin, shape): the mesh's xy bounds with ``GRID_MARGIN``, corners on multiples of ``cell``."""
    lo, hi = positions[:, :2].min(axis=0), positions[:, :2].max(axis=0)
    m = math.ceil(GRID_MARGIN / cell - 1e-9)
    j0, i0 = math.floor(lo[0] / cell + 1e-9) - m, math.floor(lo[1] / cell + 1e-9) - m
    j1, i1 = math.ceil(hi[0] / cell - 1e-9) + m, math.ceil(hi[1] / cell - 1e-9) + m
    return (j0 * cell, i0 * cell), (i1 - i0, j1 - j0)


def _cast(tris: np.ndarray, face_normal_z: np.ndarray, origin, shape, cell: float, top: float):
    """Every hit of the downward cell-centre rays: (ray index, z, normal z, face), sorted by
    ray then by descending z."""
    h, w = shape
    rows, cols = np.mgrid[0:h, 0:w]
    xy = np.stack([origin[0] + (cols.ravel() + 0.5) * cell, origin[1] + (rows.ravel() + 0.5) * cell], axis=1)
    ray_o = np.column_stack([xy, np.full(len(xy), top)])
    ray_d = np.tile([0.0, 0.0, -1.0], (len(xy), 1))
    tm = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(len(tris) * 3).reshape(-1, 3), process=False, validate=False)
    loc, ray, tri = _intersector(tm).intersects_location(ray_o, ray_d, multiple_hits=True)
    z = loc[:, 2] if len(loc) else np.zeros(0)
    order = np.lexsort((-z, ray))
    return ray[order].astype(np.int64), z[order], face_normal_z[tri[order]], tri[order].astype(np.int64)


def _levels(ray: np.ndarray, z: np.ndarray, nz: np.ndarray, step: float, height: float) -> list[tuple[float, float, int]]:
    """Floor clusters (lo, hi, cells) of the clear upward hits, largest first."""
    first = np.r_[True, ray[1:] != ray[:-1]]
    above = np.r_[np.inf, z[:-1]]
    above[first] = np.inf
    cand = (nz >= FLOOR_NORMAL_Z) & (above - z >= height)
    zs, rs = z[cand], ray[cand]
    if not len(zs):
        return []
    order = np.argsort(zs)
    zs, rs = zs[order], rs[order]
    cuts = np.nonzero(np.diff(zs) > step)[0] + 1
    out = []
    for part_z, part_r in zip(np.split(zs, cuts), np.split(rs, cuts), strict=True):
        out.append((float(part_z.min()), float(part_z.max()), int(len(np.unique(part_r))), float(np.median(part_z))))
    out.sort(key=lambda c: (-c[2], c[0]))
    return out


def analyse(positions: np.ndarray, faces: np.ndarray, face_instance: np.ndarray, *, cell: float, agent_radius: float,
            agent_height: float, camera_height: float, step_height: float = STEP_HEIGHT) -> Navigability:
    """Grids of a mesh (z up; ``face_instance`` 0 = structure) as the module doc says.
    Raises ValueError when the mesh has no floor the agent fits on."""
    tris = positions[faces].astype(np.float64)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    nz = n[:, 2] / np.maximum(np.linalg.norm(n, axis=1), 1e-12)
    origin, shape = grid_frame(positions, cell)
    h, w = shape
    ray, z, hnz, htri = _cast(tris, nz, origin, shape, cell, float(positions[:, 2].max()) + 1.0)
    clusters = _levels(ray, z, hnz, step_height, agent_height)
    if not clusters:
        raise ValueError("no floor: no upward surface with the agent's height of free space above it")
    lo_z, hi_z, _, level = clusters[0]
    levels = [Level(c[3], c[2]) for k, c in enumerate(clusters) if k == 0 or c[2] * cell**2 >= MIN_LEVEL_AREA]
    flat = h * w
    floor = np.zeros(flat, bool)
    # an upward face at the level, or a downward one (an object's base resting on the floor,
    # which may hide the floor from the ray where the two coincide)
    floor[ray[(np.abs(hnz) >= FLOOR_NORMAL_Z) & (np.abs(z - level) <= step_height)]] = True
    first = np.r_[True, ray[1:] != ray[:-1]]
    z_above = np.where(first, np.inf, np.r_[np.inf, z[:-1]])
    clear = np.zeros(flat, bool)
    clear[ray[(hnz >= FLOOR_NORMAL_Z) & (np.abs(z - level) <= step_height) & (z_above - z >= agent_height)]] = True
    clear = clear.reshape(shape)
    nxt_same = np.r_[ray[1:] == ray[:-1], False]
    z_below = np.r_[z[1:], -np.inf]
    nz_below = np.r_[hnz[1:], 0.0]

    def centre_rule(z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
        """Hits whose solid (entered here, left at the next hit below) or whose surface meets (z0, z1]."""
        closes = (nz_below < 0) | ((nz_below >= FLOOR_NORMAL_Z) & (np.abs(z_below - level) <= step_height))
        solid = (hnz > 0) & nxt_same & closes & (z > z0) & (z_below <= z1)
        surface = (z > z0) & (z <= z1)
        return solid | surface, htri

    def touched(z0: float, z1: float, sel: np.ndarray | None = None) -> np.ndarray:
        polys = band_polygons(tris if sel is None else tris[sel], z0, z1)
        out = np.zeros(shape, bool)
        for p in polys:
            out |= _touched(p, origin, cell, shape)[0]
        return out

    def enclosed(z0: float, z1: float, sel: np.ndarray | None = None) -> np.ndarray:
        """Cells whose centre lies in a region the band's geometry encloses (touching no
        geometry itself) that is narrower than the agent (a wall of open sheets) or that
        holds no clear floor (a piece of furniture without a bottom face, seen from above as
        its top): solid, as the procedural houses' boxes. Others stay open (an enclosure the
        agent never reaches anyway)."""
        s = SUPERSAMPLE
        fine = np.zeros((h * s, w * s), bool)
        for p in band_polygons(tris if sel is None else tris[sel], z0, z1):
            fine |= _touched(p, origin, cell / s, fine.shape)[0]
        holes = ndimage.binary_fill_holes(fine) & ~fine
        labels, count = ndimage.label(holes)
        if count:
            depth = ndimage.distance_transform_edt(holes) * (cell / s)
            widest = ndimage.maximum(depth, labels, index=np.arange(1, count + 1))
            clear_fine = np.repeat(np.repeat(clear, s, axis=0), s, axis=1)
            has_clear = ndimage.maximum(clear_fine, labels, index=np.arange(1, count + 1))
            solid = (np.asarray(widest) < agent_radius) | ~np.asarray(has_clear, bool)
            return np.r_[False, solid][labels][s // 2 :: s, s // 2 :: s]
        return np.zeros(shape, bool)

    def objects_enclose(z0: float, z1: float) -> np.ndarray:
        """Cells whose centre lies in a region one object's band geometry encloses (a
        wardrobe's or a bathtub's inside): that object's volume, as the procedural houses'
        footprint rule fills it, whatever the floor inside."""
        out = np.zeros(shape, bool)
        in_band = (tris[..., 2].max(axis=1) > z0) & (tris[..., 2].min(axis=1) <= z1) & (face_instance > 0)
        for k in np.unique(face_instance[in_band]).tolist():
            r0, c0, mask = enclosed_cells(band_polygons(tris[in_band & (face_instance == k)], z0, z1), origin, cell, shape)
            out[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]] |= mask
        return out

    # obstacles
    b0, b1 = level + step_height, level + agent_height
    hit, _ = centre_rule(b0, b1)
    centre = np.zeros(flat, bool)
    centre[ray[hit]] = True
    centre = centre.reshape(shape) | enclosed(b0, b1) | objects_enclose(b0, b1)
    obstacles = centre | (touched(b0, b1) & ~ndimage.binary_dilation(centre, structure=_SQUARE))
    obstacles |= ~floor.reshape(shape)
    clearance = ndimage.distance_transform_edt(~obstacles) * cell - cell / 2
    free = clearance >= agent_radius
    labels, count = ndimage.label(free)
    if count == 0:
        raise ValueError(f"no navigable floor: the floor at {level:.2f} m has no cell {agent_radius} m clear of obstacles")
    if count > 1:
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        free = labels == int(np.argmax(sizes))
    # sight at camera height
    c0, c1 = level + camera_height - SIGHT_HALF_BAND, level + camera_height + SIGHT_HALF_BAND
    hit, tri_of = centre_rule(c0, c1)
    sight = np.zeros(flat, np.int32)
    inst = face_instance[tri_of[hit]]
    sight[ray[hit]] = np.where(inst > 0, inst, -1)
    sight = sight.reshape(shape)
    sight[~floor.reshape(shape)] = -1
    sight[enclosed(c0, c1, face_instance == 0)] = -1
    sight[sight > 0] = 0  # objects: by the footprint rule below, as the procedural houses'
    held = sight != 0
    border = ndimage.binary_dilation(held, structure=_SQUARE)
    sight[touched(c0, c1, face_instance == 0) & ~border] = -1
    structure = sight == -1
    in_band = (tris[..., 2].max(axis=1) > c0) & (tris[..., 2].min(axis=1) <= c1) & (face_instance > 0)
    for k in np.unique(face_instance[in_band]).tolist():
        r0, q0, mask = occupied_cells(band_polygons(tris[in_band & (face_instance == k)], c0, c1), origin, cell, shape)
        view = sight[r0 : r0 + mask.shape[0], q0 : q0 + mask.shape[1]]
        view[mask & ~structure[r0 : r0 + mask.shape[0], q0 : q0 + mask.shape[1]]] = k
    grid = NavigableGrid(free=free, origin=origin, cell_size=cell)
    return Navigability(grid, obstacles, sight, floor.reshape(shape), level, levels, ray_engine(), flat, len(z))


def object_view_points(box: tuple[float, float, float, float], object_id: int, nav: Navigability, radius: float,
                       max_points: int) -> np.ndarray:
    g = nav.navgrid
    return view_points(box, object_id, g.free, nav.sight, g.origin, g.cell_size, radius, max_points)
