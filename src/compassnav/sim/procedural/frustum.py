"""Frustum culling for the gl renderer: the draw-ordered faces cut into chunks with their
world bounding boxes, so a frame skips the chunks wholly outside the view (a catalog house
has ~0.5M triangles, most in pieces the camera does not face) and draws the rest in the
same order: every pixel is that of drawing all faces."""

from __future__ import annotations

import numpy as np

from compassnav.sim.mesh import SceneMesh
from compassnav.sim.procedural.shading import NUM_MATERIALS

CHUNK_FACES = 4096
"""Most faces in one frustum-culling chunk (a chunk is also cut where the instance, the
material or the culling changes: one piece of furniture, one run of structure, one draw)."""


class FaceChunks:
    """Contiguous chunks of the draw-ordered ``faces`` with their world bounding boxes, for
    skipping the chunks wholly outside the view frustum (issue 19: a catalog house has
    ~0.5M triangles, most of them in pieces the camera does not face).

    Only geometry that cannot produce a fragment is skipped, and the rest is drawn in the
    same order, so every pixel (colour, depth, ids) is that of drawing all faces."""

    def __init__(self, mesh: SceneMesh, faces: np.ndarray, cap: int = CHUNK_FACES, split: np.ndarray | None = None):
        """``split``: (F,) small non-negative codes of the draw-ordered faces a chunk must not
        straddle a change of (the gl renderer's ``draw_codes``), besides the instance and the
        material."""
        n = len(faces)
        self.corners = faces.shape[1] if faces.ndim == 2 else 3
        if not n:
            self.starts = self.ends = np.zeros(0, np.int64)
            self.lo = self.hi = np.zeros((0, 3))
            return
        first = faces[:, 0]
        key = mesh.instance[first].astype(np.int64) * (NUM_MATERIALS + 1) + mesh.material[first].astype(np.int64)
        if split is not None:
            split = np.asarray(split, np.int64)
            key = key * (int(split.max()) + 1) + split
        cut = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        bounds = np.r_[cut, n]
        starts = np.concatenate([np.arange(a, b, cap) for a, b in zip(bounds[:-1], bounds[1:], strict=True)])
        self.starts = starts.astype(np.int64)
        self.ends = np.r_[starts[1:], n].astype(np.int64)
        tri = mesh.positions[faces].astype(np.float64)  # (F, 3 corners, 3)
        self.lo = np.minimum.reduceat(tri.min(axis=1), self.starts, axis=0)
        self.hi = np.maximum.reduceat(tri.max(axis=1), self.starts, axis=0)

    def visible(self, mvp: np.ndarray) -> np.ndarray:
        """(K,) bool: chunk k may reach the image of ``mvp`` (row-major world -> clip). A
        chunk is dropped only when its box lies wholly outside one clip plane (with a
        margin for rounding)."""
        rows = np.asarray(mvp, np.float64)
        planes = np.stack([rows[3] + rows[0], rows[3] - rows[0], rows[3] + rows[1],
                           rows[3] - rows[1], rows[3] + rows[2], rows[3] - rows[2]])  # (6, 4)
        a, d = planes[:, None, :3], planes[:, None, 3]
        reach = np.maximum(a * self.lo[None], a * self.hi[None]).sum(axis=2) + d  # (6, K) max over the box
        scale = (np.abs(a) * np.maximum(np.abs(self.lo), np.abs(self.hi))[None]).sum(axis=2) + np.abs(d)
        return ~(reach < -1e-6 * scale).any(axis=0)

    def draws(self, first: int, count: int, visible: np.ndarray) -> list[tuple[int, int]]:
        """``(first index, index count)`` draws covering the visible chunks of the run
        ``[first, first + count)`` (index units), consecutive visible chunks merged."""
        c = self.corners
        a, b = first // c, (first + count) // c
        k0, k1 = np.searchsorted(self.starts, a), np.searchsorted(self.starts, b)
        out: list[tuple[int, int]] = []
        for k in range(k0, k1):
            if not visible[k]:
                continue
            s, e = int(self.starts[k]) * c, int(self.ends[k]) * c
            if out and out[-1][0] + out[-1][1] == s:
                out[-1] = (out[-1][0], out[-1][1] + e - s)
            else:
                out.append((s, e - s))
        return out
