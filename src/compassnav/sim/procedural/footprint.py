"""The cells a placed catalog model occupies: the vertical projection of its geometry in a
height band (issue 19, item 4).

Why not its bounding box: the agent is stopped only by what lies between the height it
can step over and its own height. A table blocks where its top is, a chair where its seat,
legs and back are; a TV or cabinet hung above the agent's head blocks nothing; an
L-shaped sofa or a round pot blocks its own shape, not the box around it.

The rule, for a band ``(z0, z1]`` above the floor:

1. every triangle of the placed model is clipped to the band (Sutherland-Hodgman on the
   two planes) and projected onto the floor, a convex polygon (a vertical face projects to
   a segment, which still counts);
2. on a fine lattice (``SUPERSAMPLE`` sub-cells a side) every sub-cell such a polygon
   touches (closed squares, an exact separating-axis test) is marked, so a part however
   thin (a 2 cm chair leg) is never lost; regions the marks enclose are filled (a closed
   model cut by the band leaves only its outline there, and what an outline encloses no
   2-D agent reaches anyway): the piece's projected volume;
3. a grid cell is blocked where its centre lies in that volume (in a polygon, or in an
   enclosed sub-cell): the rule the primitives' boxes use, so a model that fills its box
   blocks exactly its box's cells; and, where the centre rule leaves a part out (a thin
   leg or pole no cell centre falls in), every cell the part touches that no
   centre-blocked cell of the piece borders (8-neighbourhood). So every part of the
   geometry lies in a blocked cell or in one bordering it, as a box's edge does (a leg
   splayed less than a cell beyond the seat counts as the seat's edge).

The navigable grid erodes these cells by the agent radius exactly as it erodes boxes.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy import ndimage

from compassnav.sim.assets.loader import AssetMesh

STEP_HEIGHT = 0.2
"""Metres: geometry at or below this the agent steps over (habitat-sim's navmesh
``agent_max_climb`` default). The band's top is the agent's height, its camera's."""
SUPERSAMPLE = 3  # sub-cells per grid cell a side (odd: a cell centre is a sub-cell centre)
SIGHT_HALF_BAND = 0.05  # metres either side of the camera height: what a sight line meets
_SQUARE = np.ones((3, 3), dtype=bool)


def model_triangles(asset: AssetMesh) -> np.ndarray:
    """(T, 3, 3) float64: every triangle of the model in its own frame (footprint centred
    on the origin, base on z = 0, front towards +x)."""
    tris = [p.positions.astype(np.float64)[p.faces.astype(np.int64)] for p in asset.parts if len(p.faces)]
    return np.concatenate(tris) if tris else np.zeros((0, 3, 3))


def _clip(poly: np.ndarray, h: float, above: bool) -> np.ndarray:
    """Polygons (P, M, 3) (closed loops, repeated vertices allowed) clipped to z > h
    (``above``) or z <= h: (P', M + 1, 3), those left empty dropped."""
    z = poly[..., 2]
    inside = z > h if above else z <= h
    nxt = np.roll(poly, -1, axis=1)
    inside_next = np.roll(inside, -1, axis=1)
    crosses = inside != inside_next
    dz = nxt[..., 2] - z
    t = np.where(crosses, (h - z) / np.where(crosses, dz, 1.0), 0.0)
    cut = poly + t[..., None] * (nxt - poly)
    p, m = inside.shape
    out = np.empty((p, 2 * m, 3))
    valid = np.empty((p, 2 * m), dtype=bool)
    out[:, 0::2], valid[:, 0::2] = poly, inside
    out[:, 1::2], valid[:, 1::2] = cut, crosses
    keep = valid.any(axis=1)
    out, valid = out[keep], valid[keep]
    order = np.argsort(~valid, axis=1, kind="stable")[:, : m + 1]  # the valid vertices first, in loop order
    count = valid.sum(axis=1)
    slot = np.minimum(np.arange(m + 1)[None, :], count[:, None] - 1)  # pad by repeating the last one
    return np.take_along_axis(out, np.take_along_axis(order, slot, axis=1)[..., None], axis=1)


def band_polygons(tris: np.ndarray, z0: float, z1: float) -> list[np.ndarray]:
    """The floor projections (each (P, M, 2)) of the triangles' parts with z in (z0, z1]."""
    zmin, zmax = tris[..., 2].min(axis=1), tris[..., 2].max(axis=1)
    whole = (zmin > z0) & (zmax <= z1)
    partly = ~whole & (zmax > z0) & (zmin <= z1)
    out = [tris[whole][..., :2]]
    if partly.any():
        cut = _clip(_clip(tris[partly], z0, above=True), z1, above=False)
        out.append(cut[..., :2])
    return [p for p in out if len(p)]


def _touched(polys: np.ndarray, origin: tuple[float, float], cell: float, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Two (H, W) bool grids: the closed square cells the convex polygons (P, M, 2)
    touch, and the cells whose centre lies in one of them (closed; never a segment's)."""
    touched = np.zeros(shape, dtype=bool)
    centred = np.zeros(shape, dtype=bool)
    h, w = shape
    ox, oy = origin
    lo, hi = polys.min(axis=1), polys.max(axis=1)
    inside = (hi[:, 0] >= ox) & (lo[:, 0] <= ox + w * cell) & (hi[:, 1] >= oy) & (lo[:, 1] <= oy + h * cell)
    polys, lo, hi = polys[inside], lo[inside], hi[inside]
    if not len(polys):
        return touched, centred
    j0 = np.clip(np.floor((lo[:, 0] - ox) / cell), 0, w - 1).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 0] - ox) / cell), 0, w - 1).astype(np.int64)
    i0 = np.clip(np.floor((lo[:, 1] - oy) / cell), 0, h - 1).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 1] - oy) / cell), 0, h - 1).astype(np.int64)
    edges = np.roll(polys, -1, axis=1) - polys
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)  # (P, M, 2); zero for a repeated vertex
    dots = np.einsum("pak,pvk->pav", normals, polys)
    pmin, pmax = dots.min(axis=2), dots.max(axis=2)  # (P, M): the polygon on each edge normal
    reach = cell / 2 * np.abs(normals).sum(axis=2)  # half the square's extent on each normal
    own = np.einsum("pak,pak->pa", normals, polys)  # each edge's own line on its normal
    twice_area = np.einsum("pa,pa->p", polys[..., 0], np.roll(polys[..., 1], -1, axis=1)) - np.einsum(
        "pa,pa->p", np.roll(polys[..., 0], -1, axis=1), polys[..., 1])
    sign = np.sign(twice_area)  # 0 for a segment: it holds no centre
    _mark_cells(normals, pmin, pmax, reach, own, sign, i0, i1, j0, j1, float(ox), float(oy), float(cell), touched, centred)
    return touched, centred


@numba.njit(cache=True)
def _mark_cells(normals, pmin, pmax, reach, own, sign, i0, i1, j0, j1, ox, oy, cell, touched, centred):  # pragma: no cover (compiled)
    """For each polygon and each cell of its box: the separating-axis test of the closed
    square against the polygon's edge normals (``touched``), and whether the cell's centre
    lies on the inner side of every edge (``centred``). The same expressions, in the same
    floating-point order, as the vectorised test it replaced (a two-term dot product is
    the same either way round), so the cells are bit for bit those; ~20x less time."""
    for p in range(pmin.shape[0]):
        for r in range(i0[p], i1[p] + 1):
            cy = oy + (r + 0.5) * cell
            for q in range(j0[p], j1[p] + 1):
                cx = ox + (q + 0.5) * cell
                hit = True
                inner = sign[p] != 0
                for a in range(pmin.shape[1]):
                    c = normals[p, a, 0] * cx + normals[p, a, 1] * cy
                    if pmax[p, a] < c - reach[p, a] or pmin[p, a] > c + reach[p, a]:
                        hit = False
                        break
                    if sign[p] * (own[p, a] - c) > 0:
                        inner = False
                if hit:
                    touched[r, q] = True
                    if inner:
                        centred[r, q] = True


def occupied_cells(
    polygons: list[np.ndarray], origin: tuple[float, float], cell: float, shape: tuple[int, int],
    supersample: int = SUPERSAMPLE,
) -> tuple[int, int, np.ndarray]:
    """(row, col, mask): the cells of an (H, W) grid the polygons (floor projections, as
    :func:`band_polygons` gives) occupy by the module's rule, as a patch whose corner cell
    is (row, col); an empty patch where nothing lies on the grid."""
    r0, c0, touched, held = _fine_volume(polygons, origin, cell, shape, supersample)
    if not touched.size:
        return r0, c0, np.zeros((0, 0), dtype=bool)
    s = supersample
    volume = touched | held
    centre = held[s // 2 :: s, s // 2 :: s]
    any_part = volume.reshape(volume.shape[0] // s, s, volume.shape[1] // s, s).any(axis=(1, 3))
    mask = centre | (any_part & ~ndimage.binary_dilation(centre, structure=_SQUARE))
    return r0, c0, mask


def enclosed_cells(
    polygons: list[np.ndarray], origin: tuple[float, float], cell: float, shape: tuple[int, int],
    supersample: int = SUPERSAMPLE,
) -> tuple[int, int, np.ndarray]:
    """(row, col, mask): the cells whose centre lies in a region the polygons enclose but do
    not touch (rule 2's filled holes), as :func:`occupied_cells`'s patch. The glb import
    adds these per object: a cabinet's or a bathtub's inside is the piece's volume there too."""
    r0, c0, touched, held = _fine_volume(polygons, origin, cell, shape, supersample)
    s = supersample
    return r0, c0, (held & ~touched)[s // 2 :: s, s // 2 :: s]


def _fine_volume(
    polygons: list[np.ndarray], origin: tuple[float, float], cell: float, shape: tuple[int, int], supersample: int,
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """(row, col, touched, held) on the fine lattice of the polygons' patch (one cell of
    margin): the sub-cells they touch, and those whose centre they hold or that they
    enclose (rules 1-2). Empty lattices where nothing lies on the grid."""
    empty = np.zeros((0, 0), dtype=bool)
    h, w = shape
    pts = np.concatenate([p.reshape(-1, 2) for p in polygons]) if polygons else np.zeros((0, 2))
    if not len(pts):
        return 0, 0, empty, empty
    ox, oy = origin
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c0 = max(int(math.floor((lo[0] - ox) / cell)) - 1, 0)
    r0 = max(int(math.floor((lo[1] - oy) / cell)) - 1, 0)
    c1 = min(int(math.floor((hi[0] - ox) / cell)) + 2, w)
    r1 = min(int(math.floor((hi[1] - oy) / cell)) + 2, h)
    if c1 <= c0 or r1 <= r0:
        return 0, 0, empty, empty
    s = supersample
    fine_origin = (ox + c0 * cell, oy + r0 * cell)
    fine_shape = ((r1 - r0) * s, (c1 - c0) * s)
    touched = np.zeros(fine_shape, dtype=bool)
    held = np.zeros(fine_shape, dtype=bool)
    for p in polygons:
        t, c = _touched(p, fine_origin, cell / s, fine_shape)
        touched |= t
        held |= c
    held |= ndimage.binary_fill_holes(touched) & ~touched  # enclosed by the geometry: inside the piece's volume
    return r0, c0, touched, held


def place_triangles(tris: np.ndarray, x: float, y: float, yaw: float, z: float, scale: float) -> np.ndarray:
    """The model's triangles placed as :func:`~compassnav.sim.assets.flatten.to_scene_mesh`
    places its mesh (scaled about the base centre, turned by ``yaw``, base at ``z``)."""
    c, s = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) * scale
    return tris @ turn.T + np.array([x, y, z])
