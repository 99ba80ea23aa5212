"""The gl renderer's draw order and draw runs: which faces go first, which are culled,
which program draws them.

Why apart from :mod:`render_gl`: the order is pure numpy over the mesh (tested without a GL
context), and every rule here keeps the picture: the faces are drawn in one fixed order,
as runs of one program and one culling state, so only exact depth ties could resolve
differently from one draw call of every face.
"""

from __future__ import annotations

import numpy as np

from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural.shading import NUM_MATERIALS

_HORIZONTAL_NZ = 0.9  # |normal z| above this: a floor or ceiling face (drawn last)
_CORNERS = 3  # indices a face
_FLOOR_RANK = 5  # draw rank of floors and ceilings (walls 4; objects 0-3, :func:`draw_codes`)


def cull_groups(key: int, runs: list[tuple[int, int, int]],
                unculled: np.ndarray | None = None) -> list[tuple[int, int, int, bool]]:
    """``runs`` as draw calls of one program ``key``: consecutive runs merged while they
    agree on ``uncull``: the run's faces in ``unculled`` (per draw-ordered face, from
    :func:`unculled_faces`), or where it is None, True for runs of ``Material.TEXTURED``
    (runs named by the faces' own material: catalog meshes are not closed, so back-face
    culling must not apply to them)."""
    out: list[tuple[int, int, int, bool]] = []
    for material, first, count in runs:
        uncull = material == Material.TEXTURED if unculled is None else bool(unculled[first // _CORNERS])
        if out and out[-1][3] == uncull:
            k, f, c, _ = out[-1]
            out[-1] = (k, f, c + count, uncull)
        else:
            out.append((key, first, count, uncull))
    return out


def unculled_faces(mesh: SceneMesh) -> np.ndarray:
    """(F,) bool: a face never back-face culled, a ``Material.TEXTURED`` face that
    ``mesh.closed`` does not put on a closed piece (an open artist mesh, seen from behind
    through its holes). The closed pieces' faces are culled like the primitives': their
    backs are hidden behind their fronts, so no pixel changes and llvmpipe skips the ~40%
    of a catalog house's triangles on closed pieces when they face away."""
    textured = mesh.material[mesh.faces[:, 0]] == Material.TEXTURED
    if mesh.closed is None:
        return textured
    return textured & ~np.asarray(mesh.closed, bool)


def sampled_faces(mesh: SceneMesh) -> np.ndarray:
    """(F,) bool: a ``Material.TEXTURED`` face with a texture (``layer`` >= 0), the only faces
    that need the textured program. The others (46-82% of a catalog house's textured faces:
    parts in their MTL colour) are drawn by ``PLAIN``'s program: the same ``Pattern()``, the
    same formula on the vertex colour, without sampling the texture array per fragment."""
    first = mesh.faces[:, 0]
    textured = mesh.material[first] == Material.TEXTURED
    if mesh.layer is None:
        return np.zeros(len(first), bool)
    return textured & (mesh.layer[first] >= 0)


def draw_codes(mesh: SceneMesh) -> np.ndarray:
    """(F,) int64: 2 x unculled + sampled (:func:`unculled_faces`, :func:`sampled_faces`),
    what a draw run and a frustum chunk must not mix besides the instance and the material."""
    return unculled_faces(mesh).astype(np.int64) * 2 + sampled_faces(mesh)


def occluders_order(mesh: SceneMesh) -> np.ndarray:
    """The faces' draw order (indices into ``mesh.faces``) for early depth rejection:
    objects, then walls, then floors/ceilings; the objects' faces that may be culled (the
    primitives, the catalog models' closed pieces) before their unculled ones, and within
    each the untextured before the textured (:func:`draw_codes`).

    Fragments behind an already drawn surface are culled before shading, so drawing the
    likely occluders first saves shading work (~10% CPU a 640x480 frame in a 7k-triangle
    house). Grouping the objects' faces by culling and texture makes each group one draw
    run (a model's closed and open, textured and plain pieces alternate in its file order:
    thousands of runs in a catalog house otherwise). The picture is unchanged: only exact
    depth ties could resolve differently. A mesh without catalog faces keeps its old order.
    """
    first = mesh.faces[:, 0]
    horizontal = np.abs(mesh.normals[first, 2]) > _HORIZONTAL_NZ
    obj = mesh.instance[first] > 0
    rank = np.where(obj, draw_codes(mesh), np.where(horizontal, _FLOOR_RANK, _FLOOR_RANK - 1))
    return np.argsort(rank, kind="stable")


def occluders_first(mesh: SceneMesh) -> np.ndarray:
    """The faces in :func:`occluders_order`."""
    return np.ascontiguousarray(mesh.faces[occluders_order(mesh)], dtype=np.uint32)


def material_runs(mesh: SceneMesh, faces: np.ndarray, split: np.ndarray | None = None) -> list[tuple[int, int, int]]:
    """``(material, first index, index count)`` of each run of consecutive ``faces`` with one
    material (ids outside the pattern table count as PLAIN, as the shader reads them, and
    ``TEXTURED`` faces without a texture too, :func:`sampled_faces`), also cut where
    ``split`` (per face, e.g. :func:`draw_codes`) changes.

    Drawing the runs in order, each with its material's specialised program, draws the
    faces in exactly the order of one draw call: the same surfaces win every pixel."""
    if not len(faces):
        return []
    mat = mesh.material[faces[:, 0]].astype(np.int64)
    mat = np.where((mat >= 0) & (mat < NUM_MATERIALS), mat, Material.PLAIN)
    if mesh.layer is not None:
        mat = np.where((mat == Material.TEXTURED) & (mesh.layer[faces[:, 0]] < 0), Material.PLAIN, mat)
    else:
        mat = np.where(mat == Material.TEXTURED, Material.PLAIN, mat)
    change = mat[1:] != mat[:-1]
    if split is not None:
        change |= split[1:] != split[:-1]
    starts = np.flatnonzero(np.r_[True, change])
    ends = np.r_[starts[1:], len(mat)]
    corners = faces.shape[1]
    return [(int(mat[a]), int(a) * corners, int(b - a) * corners) for a, b in zip(starts, ends, strict=True)]
