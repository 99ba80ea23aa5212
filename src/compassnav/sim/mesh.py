"""Triangle meshes as flat numpy arrays, the exchange format between the procedural
house builder and the renderers."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np


class Material:
    """Procedural surface patterns, applied by both renderers from world coordinates."""

    PLAIN = 0
    WOOD_FLOOR = 1
    TILE = 2
    CARPET = 3
    PLASTER = 4
    FABRIC = 5
    SCREEN = 6
    TEXTURED = 7  # a catalog model: its texture (``layer`` >= 0) or vertex colour; culled only where ``closed``


@dataclass
class SceneMesh:
    """Non-indexed-by-material triangle soup.

    Vertices are not shared across objects so per-vertex ``instance`` and ``material``
    are constant over each triangle. ``instance`` is the :class:`SceneObject` id, 0 for
    structure (walls, floor, ceiling).
    """

    positions: np.ndarray  # (V, 3) float32, world metres, z up
    normals: np.ndarray  # (V, 3) float32, unit
    colors: np.ndarray  # (V, 3) uint8
    instance: np.ndarray  # (V,) int32
    material: np.ndarray  # (V,) uint8
    faces: np.ndarray  # (F, 3) uint32
    # Textures (catalog models, issue 19): per-vertex uv (OpenGL origin, bottom-left) and
    # the index into ``textures`` (-1: none), both None for a mesh without any; ``colors``
    # stays the untextured fallback (the ray renderer and the generic gl shader use it).
    uv: np.ndarray | None = None  # (V, 2) float32
    layer: np.ndarray | None = None  # (V,) int32
    textures: tuple[np.ndarray, ...] = ()  # each (H, W, 3) uint8, row 0 the image top
    # Per face: on a closed, outward-wound piece of a catalog model (sim/assets/closed.py),
    # so the gl renderer may cull it seen from behind (other ``TEXTURED`` faces are never
    # culled: artist meshes are open); None for a mesh that marks none.
    closed: np.ndarray | None = None  # (F,) bool
    # Solid boxes (x0, y0, z0, x1, y1, z1) the faces draw closed on their sides (a house's
    # floor-to-ceiling walls), for the gl renderer's occlusion culling (procedural/occlusion.py).
    # They change no pixel, so the digest leaves them out; None: no occluders known.
    occluders: np.ndarray | None = None  # (K, 6) float64

    @property
    def textured(self) -> bool:
        return bool(self.textures)

    @property
    def num_triangles(self) -> int:
        return int(len(self.faces))

    @staticmethod
    def empty() -> SceneMesh:
        return SceneMesh(
            np.zeros((0, 3), np.float32),
            np.zeros((0, 3), np.float32),
            np.zeros((0, 3), np.uint8),
            np.zeros((0,), np.int32),
            np.zeros((0,), np.uint8),
            np.zeros((0, 3), np.uint32),
        )

    @staticmethod
    def concatenate(meshes: list[SceneMesh]) -> SceneMesh:
        if not meshes:
            return SceneMesh.empty()
        offsets = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
        uv = layer = None
        textures: tuple[np.ndarray, ...] = ()
        if any(m.uv is not None for m in meshes):  # the untextured parts get uv 0, layer -1
            uv = np.concatenate([m.uv if m.uv is not None else np.zeros((len(m.positions), 2)) for m in meshes])
            uv = uv.astype(np.float32)
            parts, slots, kept = [], {}, []  # slots: id(texture) -> its layer (one layer per image object)
            for m in meshes:
                own = m.layer if m.layer is not None else np.full(len(m.positions), -1)
                if len(own) and own.max() >= len(m.textures):
                    raise ValueError(f"a layer names image {int(own.max())} of a mesh with {len(m.textures)}")
                for t in m.textures:
                    if id(t) not in slots:  # the same image placed again keeps its first layer
                        slots[id(t)] = len(kept)
                        kept.append(t)
                remap = np.array([slots[id(t)] for t in m.textures] + [-1], np.int64)
                parts.append(remap[np.where(own >= 0, own, -1)])
            textures = tuple(kept)
            layer = np.concatenate(parts).astype(np.int32)
        closed = None
        if any(m.closed is not None for m in meshes):  # faces of the others: not known to be closed
            closed = np.concatenate([m.closed if m.closed is not None else np.zeros(len(m.faces), bool)
                                     for m in meshes]).astype(bool)
        return SceneMesh(
            np.concatenate([m.positions for m in meshes]).astype(np.float32),
            np.concatenate([m.normals for m in meshes]).astype(np.float32),
            np.concatenate([m.colors for m in meshes]).astype(np.uint8),
            np.concatenate([m.instance for m in meshes]).astype(np.int32),
            np.concatenate([m.material for m in meshes]).astype(np.uint8),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]).astype(np.uint32),
            uv, layer, textures, closed,
            np.concatenate(boxes) if (boxes := [m.occluders for m in meshes if m.occluders is not None]) else None,
        )

    def digest(self) -> str:
        """sha256 over all arrays: equal digests mean bit-identical meshes. The texture
        arrays and the ``closed`` flags count only where present, so an untextured mesh
        keeps the digest it had before meshes could carry textures; the ``occluders`` do
        not count (they change no pixel)."""
        h = hashlib.sha256()
        for a in (self.positions, self.normals, self.colors, self.instance, self.material, self.faces):
            h.update(np.ascontiguousarray(a).tobytes())
        if self.uv is not None:
            h.update(np.ascontiguousarray(self.uv, np.float32).tobytes())
            h.update(np.ascontiguousarray(self.layer, np.int32).tobytes())
            for t in self.textures:
                h.update(repr(t.shape).encode())
                h.update(np.ascontiguousarray(t).tobytes())
        if self.closed is not None:
            h.update(b"closed")
            h.update(np.ascontiguousarray(self.closed, np.bool_).tobytes())
        return h.hexdigest()
