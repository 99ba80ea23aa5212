"""Convex primitives (box, cylinder/frustum, sphere, cone, quad) as triangle arrays.

Every primitive is returned as a ``(T, 3, 3)`` float64 array of triangles in a local
frame, wound counter-clockwise seen from outside, so normals computed by cross product
point outward (flat shading: one normal per triangle). :class:`PartList` collects
coloured parts of one object, places them in the world (yaw + translation) and emits a
:class:`~compassnav.sim.mesh.SceneMesh` with the object's instance id on every vertex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from compassnav.sim.mesh import Material, SceneMesh

DEFAULT_SEGMENTS = 12  # cylinder / cone sides: round enough, cheap in triangles
SPHERE_RINGS = 5
SPHERE_SEGMENTS = 8

# corner k of a box has x from bit 0, y from bit 1, z from bit 2
_BOX_FACES = np.array(
    [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]]
)


def tri_normals(tris: np.ndarray) -> np.ndarray:
    """Unnormalised (T, 3) normals of (T, 3, 3) triangles (np.cross is slow on small arrays)."""
    a = tris[:, 1] - tris[:, 0]
    b = tris[:, 2] - tris[:, 0]
    return np.stack(
        [a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2], a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]],
        axis=1,
    )


def _orient_outward(tris: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Flip triangles whose normal points toward ``inside`` (valid for convex solids)."""
    n = tri_normals(tris)
    c = tris.mean(axis=1) - inside
    flip = np.einsum("ij,ij->i", n, c) < 0
    tris = tris.copy()
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return tris


def _quads_to_tris(quads: np.ndarray) -> np.ndarray:
    """(Q, 4, 3) planar quads (corner order around the rim) -> (2Q, 3, 3)."""
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _unit_box() -> np.ndarray:
    k = np.arange(8)
    corners = 0.5 * np.stack([(k & 1) * 2 - 1, ((k >> 1) & 1) * 2 - 1, ((k >> 2) & 1) * 2 - 1], axis=1).astype(np.float64)
    return _orient_outward(_quads_to_tris(corners[_BOX_FACES]), np.zeros(3))


_UNIT_BOX = _unit_box()  # (12, 3, 3), outward winding, side 1 centred at the origin


def box(center: tuple[float, float, float], size: tuple[float, float, float]) -> np.ndarray:
    """Axis-aligned box (local frame), 12 triangles."""
    return _UNIT_BOX * np.asarray(size, dtype=np.float64) + np.asarray(center, dtype=np.float64)


def box_from_bottom(x: float, y: float, z0: float, sx: float, sy: float, sz: float) -> np.ndarray:
    """Box standing on height ``z0`` centred at (x, y): the common furniture case."""
    return box((x, y, z0 + sz / 2.0), (sx, sy, sz))


def frustum(
    x: float, y: float, z0: float, radius_bottom: float, radius_top: float, height: float,
    segments: int = DEFAULT_SEGMENTS,
) -> np.ndarray:
    """Vertical cylinder / truncated cone from z0 to z0 + height, with caps."""
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    bot = np.column_stack([x + radius_bottom * ring[:, 0], y + radius_bottom * ring[:, 1], np.full(segments, z0)])
    top = np.column_stack([x + radius_top * ring[:, 0], y + radius_top * ring[:, 1], np.full(segments, z0 + height)])
    nxt = np.roll(np.arange(segments), -1)
    sides = _quads_to_tris(np.stack([bot, bot[nxt], top[nxt], top], axis=1))
    cb = np.array([x, y, z0])
    ct = np.array([x, y, z0 + height])
    caps = [np.stack([np.broadcast_to(cb, bot.shape), bot[nxt], bot], axis=1)]
    if radius_top > 1e-6:
        caps.append(np.stack([np.broadcast_to(ct, top.shape), top, top[nxt]], axis=1))
    else:
        sides = sides[: segments]  # the top ring collapsed: keep non-degenerate halves
    tris = np.concatenate([sides] + caps)
    return _orient_outward(tris, np.array([x, y, z0 + height / 2.0]))


def cylinder(x: float, y: float, z0: float, radius: float, height: float, segments: int = DEFAULT_SEGMENTS) -> np.ndarray:
    return frustum(x, y, z0, radius, radius, height, segments)


def cone(x: float, y: float, z0: float, radius: float, height: float, segments: int = DEFAULT_SEGMENTS) -> np.ndarray:
    return frustum(x, y, z0, radius, 0.0, height, segments)


def sphere(
    center: tuple[float, float, float], radius: float, scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
    rings: int = SPHERE_RINGS, segments: int = SPHERE_SEGMENTS,
) -> np.ndarray:
    """Low-poly UV sphere (ellipsoid with ``scale``); poles are triangle fans."""
    c = np.asarray(center, dtype=np.float64)
    s = np.asarray(scale, dtype=np.float64) * radius
    phi = np.linspace(0.0, math.pi, rings + 1)
    th = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    p, t = np.meshgrid(phi, th, indexing="ij")
    pts = c + s * np.stack([np.sin(p) * np.cos(t), np.sin(p) * np.sin(t), np.cos(p)], axis=-1)
    nxt = np.roll(np.arange(segments), -1)
    tris = [np.stack([pts[0], pts[1, nxt], pts[1]], axis=1), np.stack([pts[-1], pts[-2], pts[-2, nxt]], axis=1)]
    for r in range(1, rings - 1):
        tris.append(_quads_to_tris(np.stack([pts[r], pts[r, nxt], pts[r + 1, nxt], pts[r + 1]], axis=1)))
    return _orient_outward(np.concatenate(tris), c)


def quad(corners: np.ndarray, normal: tuple[float, float, float]) -> np.ndarray:
    """Planar quad (4, 3) wound so its normal matches ``normal`` (floors, ceilings)."""
    tris = _quads_to_tris(np.asarray(corners, dtype=np.float64)[None])
    n = tri_normals(tris)
    flip = n @ np.asarray(normal, dtype=np.float64) < 0
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return tris


def rect_xy(x0: float, y0: float, x1: float, y1: float, z: float, up: bool = True) -> np.ndarray:
    """Horizontal rectangle at height z, facing up (floor) or down (ceiling)."""
    corners = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
    return quad(corners, (0.0, 0.0, 1.0 if up else -1.0))


@dataclass
class PartList:
    """Coloured parts of one object in its local frame (x forward, z up)."""

    tris: list[np.ndarray] = field(default_factory=list)
    colors: list[np.ndarray] = field(default_factory=list)
    materials: list[int] = field(default_factory=list)

    def add(self, tris: np.ndarray, color: np.ndarray | tuple[int, int, int], material: int = Material.PLAIN) -> None:
        self.tris.append(tris)
        self.colors.append(np.clip(np.asarray(color, dtype=np.float64), 0, 255).astype(np.uint8))
        self.materials.append(int(material))

    @property
    def num_triangles(self) -> int:
        return sum(len(t) for t in self.tris)

    def to_mesh(self, instance: int, yaw: float = 0.0, offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> SceneMesh:
        """Rotate by ``yaw`` about z, translate by ``offset``, and flatten to a SceneMesh."""
        if not self.tris:
            return SceneMesh.empty()
        counts = np.array([len(t) for t in self.tris])
        tris = np.concatenate(self.tris)
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        tris = tris @ rot.T + np.asarray(offset, dtype=np.float64)
        n = tri_normals(tris)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        n_verts = 3 * len(tris)
        colors = np.repeat(np.stack(self.colors), counts * 3, axis=0)
        materials = np.repeat(np.array(self.materials, dtype=np.uint8), counts * 3)
        return SceneMesh(
            positions=tris.reshape(-1, 3).astype(np.float32),
            normals=np.repeat(n, 3, axis=0).astype(np.float32),
            colors=colors,
            instance=np.full(n_verts, instance, dtype=np.int32),
            material=materials,
            faces=np.arange(n_verts, dtype=np.uint32).reshape(-1, 3),
        )
