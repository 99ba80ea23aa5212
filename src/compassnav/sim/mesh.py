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
        return SceneMesh(
            np.concatenate([m.positions for m in meshes]).astype(np.float32),
            np.concatenate([m.normals for m in meshes]).astype(np.float32),
            np.concatenate([m.colors for m in meshes]).astype(np.uint8),
            np.concatenate([m.instance for m in meshes]).astype(np.int32),
            np.concatenate([m.material for m in meshes]).astype(np.uint8),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]).astype(np.uint32),
        )

    def digest(self) -> str:
        """sha256 over all arrays: equal digests mean bit-identical meshes."""
        h = hashlib.sha256()
        for a in (self.positions, self.normals, self.colors, self.instance, self.material, self.faces):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()
