"""A catalog model with fewer triangles: a level of detail made once per model.

Why: the artists' models are made for close-up stills (a median of 7.4k triangles, up to
128k for a potted plant), so a furnished house holds ~380k triangles against ~5k with the
primitives, and the CPU renderer's cost is per triangle. At the distances the agent sees
furniture from, a model of ~1.5k triangles draws the same picture (``bench_lod.py``
compares them), so each model is simplified to ``HouseConfig.model_triangles`` before it
is placed.

How: MeshLab's quadric edge collapse (pymeshlab), the variant that keeps texture
coordinates (a collapse across a texture seam is charged for the texture's distortion
too), per material part, each part given the model's budget in proportion to its
triangles. Parts are welded by position first (the OBJ reader splits a vertex wherever its
texture coordinate or normal changes, which would make every seam a hole the collapse
must keep). Collapses keep one of the two vertices (no "optimal placement", which moved
vertices up to 8 cm outside a model's box), and the result is sized to the catalog entry
again. Boundaries are not preserved: a plant's leaves are open sheets, and keeping
every leaf's outline leaves them at ten times the budget. After the collapse the normals
are recomputed, smooth within ``CREASE_DEG`` and split across sharper edges, since the
artist's normals no longer fit the new faces.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from compassnav.sim.assets.loader import AssetMesh, MeshPart

LOD_METHOD = "meshlab-quadric-texture-v1"
"""Names the simplification: part of a dataset's asset-source record and of the cache key."""
CREASE_DEG = 45.0
"""Faces meeting at a sharper angle get separate normals (a box's edge stays sharp)."""
MIN_PART_TRIANGLES = 24
"""A part this small is kept as the artist made it (a screen, a button): its budget share
would be a few triangles, which the collapse cannot keep shaped."""
_WELD_M = 1e-6  # metres: positions closer than this are one vertex
log = logging.getLogger(__name__)
_NORMAL_DIGITS = 4  # a corner normal rounded to this many decimals decides vertex identity


def meshlab_version() -> str:
    """The installed pymeshlab's version (a different one may simplify differently)."""
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415

    try:
        return version("pymeshlab")
    except PackageNotFoundError:
        raise ImportError("sim.house.model_triangles simplifies the catalog models with pymeshlab, which is not "
                          "installed: pip install pymeshlab, or --set sim.house.model_triangles=null for the "
                          "full meshes") from None


def lod_name(max_triangles: int | None) -> str | None:
    """The level of detail's identity: method, budget and library version (None: the full mesh)."""
    return None if max_triangles is None else f"{LOD_METHOD}:{max_triangles}:pymeshlab-{meshlab_version()}"


def simplify(asset: AssetMesh, max_triangles: int) -> AssetMesh:
    """``asset`` with at most about ``max_triangles`` triangles (a model already within the
    budget is returned unchanged; small parts are kept whole, so a model of many small
    parts may stay above it, and so is a part MeshLab refuses, with a warning: the same
    part every time, so the house is still a function of its inputs)."""
    total = asset.num_triangles
    if total <= max_triangles:
        return asset
    parts = tuple(
        part if len(part.faces) <= MIN_PART_TRIANGLES
        else _simplify_part(part, max(MIN_PART_TRIANGLES, round(len(part.faces) * max_triangles / total)))
        for part in asset.parts
    )  # fmt: skip
    return _sized_as(replace(asset, parts=parts), asset.bounds)


def _sized_as(asset: AssetMesh, bounds: np.ndarray) -> AssetMesh:
    """``asset`` stretched per axis onto ``bounds``. The collapse keeps a subset of the
    vertices (no optimal placement, so nothing grows past the original), but may drop an
    extreme one (a few cm on 10 of 177 models): the model is sized to its catalog entry
    again, as the loader sized the original, so its footprint stays its piece's box."""
    lo, hi = asset.bounds
    extent = hi - lo
    scale = np.where(extent > 0, (bounds[1] - bounds[0]) / np.maximum(extent, 1e-12), 1.0)
    parts = []
    for p in asset.parts:
        normals = p.normals / scale
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)  # (an OBJ may hold zero normals)
        parts.append(replace(p, positions=((p.positions - lo) * scale + bounds[0]).astype(np.float32),
                             normals=normals.astype(np.float32)))  # fmt: skip
    return replace(asset, parts=tuple(parts))


def _simplify_part(part: MeshPart, target: int) -> MeshPart:
    import pymeshlab  # noqa: PLC0415  (only where a level of detail is asked for)

    textured = part.uv is not None
    ms = pymeshlab.MeshSet()
    if textured:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=part.positions.astype(np.float64), face_matrix=part.faces.astype(np.int32),
                                   v_tex_coords_matrix=part.uv.astype(np.float64)))  # fmt: skip
        ms.compute_texcoord_transfer_vertex_to_wedge()  # seams live on the corners from here on
    else:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=part.positions.astype(np.float64), face_matrix=part.faces.astype(np.int32)))
    try:
        ms.meshing_merge_close_vertices(threshold=pymeshlab.PureValue(_WELD_M))
        if textured:
            ms.meshing_decimation_quadric_edge_collapse_with_texture(targetfacenum=target, preserveboundary=False,
                                                                     optimalplacement=False)
        else:
            ms.meshing_decimation_quadric_edge_collapse(targetfacenum=target, preserveboundary=False,
                                                        preservenormal=True, planarquadric=True, optimalplacement=False)  # fmt: skip
    except pymeshlab.PyMeshLabException as e:  # a part MeshLab refuses (e.g. inconsistent uvs): kept as made
        log.warning("level of detail: a part of %d triangles kept whole, MeshLab refused it (%s)", len(part.faces), e)
        return part
    out = ms.current_mesh()
    vertices = out.vertex_matrix()
    faces = out.face_matrix().astype(np.int64)
    keep = _non_degenerate(vertices, faces) if len(faces) else np.zeros(0, bool)
    if not keep.any():  # nothing with an area left (a part of degenerate triangles): kept as made
        return part
    faces = faces[keep]
    corner_uv = out.wedge_tex_coord_matrix().reshape(-1, 3, 2)[keep] if textured else None
    return _indexed(part, vertices, faces, corner_uv)


def _non_degenerate(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    return np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) > 0


def _indexed(part: MeshPart, vertices: np.ndarray, faces: np.ndarray, corner_uv: np.ndarray | None) -> MeshPart:
    """The part's arrays from welded vertices and per-corner texture coordinates: one
    output vertex per distinct (position, texture coordinate, normal) a corner has."""
    normals = _crease_normals(vertices, faces)
    columns = [faces.reshape(-1, 1).astype(np.float64), np.round(normals.reshape(-1, 3), _NORMAL_DIGITS)]
    if corner_uv is not None:
        columns.append(corner_uv.reshape(-1, 2))
    key = np.concatenate(columns, axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    corner_vertex = faces.reshape(-1)[first]
    uv = corner_uv.reshape(-1, 2)[first].astype(np.float32) if corner_uv is not None else None
    return replace(part, positions=vertices[corner_vertex].astype(np.float32),
                   normals=normals.reshape(-1, 3)[first].astype(np.float32), uv=uv,
                   faces=inverse.reshape(-1, 3).astype(np.uint32))  # fmt: skip


def _crease_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3, 3) unit normal at each face corner: the area-weighted mean of the normals of
    the faces around that vertex that meet this face within ``CREASE_DEG``."""
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    unit = cross / np.maximum(np.linalg.norm(cross, axis=1, keepdims=True), 1e-20)
    corner_vertex = faces.reshape(-1)
    corner_face = np.repeat(np.arange(len(faces)), 3)
    order = np.argsort(corner_vertex, kind="stable")
    sorted_vertex = corner_vertex[order]
    start = np.searchsorted(sorted_vertex, sorted_vertex, side="left")
    count = np.searchsorted(sorted_vertex, sorted_vertex, side="right") - start
    # every (corner, corner of the same vertex) pair
    mine = np.repeat(np.arange(len(order)), count)
    offset = np.arange(len(mine)) - np.repeat(np.cumsum(count) - count, count)
    theirs = start[mine] + offset
    f_mine, f_theirs = corner_face[order[mine]], corner_face[order[theirs]]
    smooth = np.einsum("ij,ij->i", unit[f_mine], unit[f_theirs]) >= math.cos(math.radians(CREASE_DEG))
    summed = np.zeros((len(order), 3))
    np.add.at(summed, mine[smooth], cross[f_theirs[smooth]])  # |cross| = 2 x area: area weighting
    out = np.empty_like(summed)
    out[order] = summed
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-20)
    return out.reshape(-1, 3, 3)
