"""A loaded catalog model as the renderers' :class:`SceneMesh`, placed in a house.

Why: the gl renderer samples a catalog model's textures (uv, layer and the images ride
on the mesh), but the ray renderer and the generic gl shader draw per-vertex colours.
So a textured vertex also takes the colour of a box-filtered copy of its texture
(``TEXTURE_SUMMARY_PX`` on a side): a vertex on a patterned cover shows the pattern's
local average rather than whichever texel it happens to hit.

Each face also says whether it lies on a closed, outward-wound piece (``SceneMesh.closed``,
:func:`model_closed_faces`): those the gl renderer may cull seen from behind.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import replace

import numpy as np
from PIL import Image

from compassnav.sim.assets.closed import closed_faces
from compassnav.sim.assets.loader import AssetMesh, MeshPart
from compassnav.sim.mesh import Material, SceneMesh

TEXTURE_SUMMARY_PX = 16  # side of the box-filtered texture vertex colours are read from


def _summary(texture: np.ndarray) -> np.ndarray:
    rgb = Image.fromarray(texture[..., :3])
    side = min(TEXTURE_SUMMARY_PX, rgb.width, rgb.height)
    return np.asarray(rgb.resize((side, side), Image.Resampling.BOX), dtype=np.uint8)


def vertex_colors(part: MeshPart) -> np.ndarray:
    """(V, 3) uint8: the texture's local average at each vertex's uv (wrapping, as
    OpenGL's REPEAT), or the material's diffuse colour when it has no texture."""
    if part.texture is None or part.uv is None:
        return np.tile(np.array(part.color, np.uint8), (len(part.positions), 1))
    small = _summary(part.texture)
    h, w = small.shape[:2]
    u = np.mod(part.uv[:, 0], 1.0)
    v = np.mod(part.uv[:, 1], 1.0)
    cols = np.minimum((u * w).astype(np.int64), w - 1)
    rows = np.minimum(((1.0 - v) * h).astype(np.int64), h - 1)  # uv origin is bottom-left
    return small[rows, cols]


def _while_alive(table: dict[int, np.ndarray], owner: object, make) -> np.ndarray:
    """``make()``, worked out once per ``owner`` object and dropped from ``table`` when the
    owner dies (keyed by id, which is unique while the owner lives); read-only, as shared."""
    key = id(owner)
    value = table.get(key)
    if value is None:
        value = make()
        value.setflags(write=False)
        table[key] = value
        weakref.finalize(owner, table.pop, key, None)
    return value


_RGB: dict[int, np.ndarray] = {}  # id(texture) -> its RGB planes, while the texture lives


def _rgb(texture: np.ndarray) -> np.ndarray:
    """The texture's RGB planes as one array object per texture, whichever placement asks:
    :meth:`SceneMesh.concatenate` keeps one layer per image object, so a model placed five
    times in a house uploads its images once (val house 2: 48 layers -> 26). An RGB
    texture is its own planes (never cached: the cache would keep it alive); an RGBA one's
    copy is kept while the texture lives."""
    if texture.shape[2] == 3 and texture.flags.c_contiguous:
        return texture
    return _while_alive(_RGB, texture, lambda: np.ascontiguousarray(texture[..., :3]))


_CLOSED: dict[int, np.ndarray] = {}  # id(AssetMesh) -> its faces' flags, while the model lives


def model_closed_faces(asset: AssetMesh) -> np.ndarray:
    """(F,) bool over the model's faces, part after part: on a closed piece of its part
    (:func:`~compassnav.sim.assets.closed.closed_faces`). Worked out once per loaded model
    (the library keeps each model's one :class:`AssetMesh`), not once per placement.

    Pieces are looked for within each part: across the whole model (a box whose sides are
    different materials) they add 0.3% of the triangles of the mapped models at the default
    level of detail, not worth a second pass."""

    def flags() -> np.ndarray:
        offsets = np.cumsum([0] + [len(p.positions) for p in asset.parts])
        return closed_faces(np.concatenate([p.positions for p in asset.parts] or [np.zeros((0, 3))]),
                            np.concatenate([p.faces.astype(np.int64) + o for p, o in zip(asset.parts, offsets[:-1], strict=True)]
                                           or [np.zeros((0, 3), np.int64)]),
                            np.repeat(np.arange(len(asset.parts)), np.diff(offsets)))  # fmt: skip

    return _while_alive(_CLOSED, asset, flags)


def to_scene_mesh(asset: AssetMesh, instance: int, x: float, y: float, yaw: float, z: float = 0.0,
                  scale: float = 1.0) -> SceneMesh:
    """The model scaled uniformly by ``scale`` (about its base centre), turned by ``yaw``
    (its front, +x, then faces ``yaw``) and moved so its footprint centre is at (x, y)
    and its base at height ``z``; every vertex carries
    ``instance`` and ``Material.TEXTURED`` (the gl renderer samples the part's texture
    where it has one and culls only those of its closed pieces, ``closed``), and the
    texture-average colour the other renderers draw."""
    c, s = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    placed = turn * scale  # uniform: the normals keep the plain turn
    meshes = []
    for part in asset.parts:
        n = len(part.positions)
        # each part names its own image; concatenate gives parts sharing an image one layer
        textures = (_rgb(part.texture),) if part.texture is not None and part.uv is not None else ()
        layer = 0 if textures else -1
        meshes.append(SceneMesh(
            (part.positions @ placed.T + np.array([x, y, z])).astype(np.float32),
            (part.normals @ turn.T).astype(np.float32),
            vertex_colors(part),
            np.full(n, instance, np.int32),
            np.full(n, Material.TEXTURED, np.uint8),
            part.faces.astype(np.uint32),
            part.uv if layer >= 0 else np.zeros((n, 2), np.float32),
            np.full(n, layer, np.int32),
            textures,
        ))  # fmt: skip
    return replace(SceneMesh.concatenate(meshes), closed=model_closed_faces(asset))


def squashed(asset: AssetMesh, depth: float) -> AssetMesh:
    """``asset`` scaled front to back (its x) to ``depth`` metres about its footprint
    centre, the normals kept perpendicular to the surfaces (inverse transpose): a door or
    window set into a wall's thickness, which no uniform scale gives."""
    lo, hi = asset.bounds
    extent = float(hi[0] - lo[0])
    if not depth > 0.0 or not extent > 0.0:
        raise ValueError(f"cannot squash {asset.model.id} ({extent:.3f} m deep) to {depth} m")
    factor, centre = depth / extent, float(lo[0] + hi[0]) / 2
    parts = []
    for part in asset.parts:
        positions = part.positions.copy()
        positions[:, 0] = centre + (positions[:, 0] - centre) * factor
        normals = part.normals.astype(np.float64)
        normals[:, 0] /= factor
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        parts.append(replace(part, positions=positions.astype(np.float32), normals=normals.astype(np.float32)))
    return replace(asset, parts=tuple(parts))
