"""Occlusion culling by the walls for the gl renderer: a piece of furniture that stands
wholly behind walls from where the camera is draws no pixel, so its faces are not sent.

Why: after frustum culling, about two thirds of a catalog house's furniture triangles
that a frame still draws belong to pieces in other rooms that no pixel shows (measured on
val houses 0-3 at 960x540), and llvmpipe pays for every triangle it sets up, hidden or not.

The rule is geometric and conservative. A wall box that stands from the floor to the
ceiling hides, seen from a camera between the two, every point whose floor projection is
reached from the camera's only through the box: the line of sight's height there lies
between the camera's and the point's, inside the wall. On the floor plan, the circle around
the camera is cut into ``ANGLE_BINS`` wedges. A wedge a wall covers wholly is hidden beyond
the farthest point where a ray of the wedge leaves the wall; a piece is dropped only when, in
every wedge its box touches, the box's nearest point lies beyond that. Both extremes are
exact: a box's distance over a wedge has them where the wedge's rays cross its sides, at its
corners, or at a side's point nearest the camera, so that is a few points to try. The walls
are shrunk by ``MARGIN_M``, so a dropped piece's every point lies a centimetre or more
behind a wall's near face along its own line of sight: its fragments would all have lost the
depth test, and every pixel is that of drawing all faces (``tests/test_render_occlusion.py``
compares frames bit for bit). A piece lower than the floor or higher than the ceiling, or
with the camera inside its box, is kept; so is a piece seen past a wall's end or through a
doorway, since a wedge only partly covered by one wall hides nothing.
"""

from __future__ import annotations

import math

import numba
import numpy as np

ANGLE_BINS = 2048
"""Angular bins around the camera (0.18 deg each): a bin only partly covered by one wall
(where two walls meet, at a doorway's edge) hides nothing, so finer bins hide more."""

MARGIN_M = 0.01
"""Walls are shrunk by this much on each side: a dropped piece lies at least this far
behind a wall's near face along every line of sight (far above the depth buffer's
resolution and the test's rounding)."""


class WallOcclusion:
    """Which draw chunks the walls hide from a camera position.

    ``walls``: (W, 6) boxes (x0, y0, z0, x1, y1, z1) of solid walls the mesh draws closed on
    their sides; ``chunk_instance``: (K,) the instance of each chunk (0, the structure, is
    never dropped); ``chunk_lo`` / ``chunk_hi``: (K, 3) the chunks' world boxes."""

    def __init__(self, walls: np.ndarray, chunk_instance: np.ndarray, chunk_lo: np.ndarray, chunk_hi: np.ndarray) -> None:
        walls = np.asarray(walls, np.float64).reshape(-1, 6)
        self.walls = walls.copy()
        self.walls[:, :2] += MARGIN_M
        self.walls[:, 3:5] -= MARGIN_M
        self.walls = self.walls[(self.walls[:, 0] < self.walls[:, 3]) & (self.walls[:, 1] < self.walls[:, 4])]
        inst = np.asarray(chunk_instance, np.int64)
        pieces = np.unique(inst[inst > 0])
        self.piece_of_chunk = np.searchsorted(pieces, inst)  # valid where inst > 0
        self.droppable = inst > 0
        lo = np.full((len(pieces), 3), np.inf)
        hi = np.full((len(pieces), 3), -np.inf)
        k = self.piece_of_chunk[self.droppable]
        np.minimum.at(lo, k, np.asarray(chunk_lo, np.float64)[self.droppable])
        np.maximum.at(hi, k, np.asarray(chunk_hi, np.float64)[self.droppable])
        self.pieces = np.concatenate([lo, hi], axis=1)  # (P, 6)

    def visible(self, eye: np.ndarray) -> np.ndarray:
        """(K,) bool: chunk k may show a pixel to a camera at ``eye`` (world x, y, z)."""
        out = np.ones(len(self.droppable), bool)
        if not len(self.pieces) or not len(self.walls):
            return out
        hidden = _hidden_pieces(float(eye[0]), float(eye[1]), float(eye[2]), self.walls, self.pieces, ANGLE_BINS)
        out[self.droppable] = ~hidden[self.piece_of_chunk[self.droppable]]
        return out


@numba.njit(cache=True)
def _slab(c, d, lo, hi, t_in, t_out):  # pragma: no cover (compiled)
    """(t_in, t_out) narrowed to where the line c + t d lies in [lo, hi] on one axis;
    (1, 0), empty, where it never does."""
    if abs(d) < 1e-15:
        return (t_in, t_out) if lo < c < hi else (1.0, 0.0)
    t0, t1 = (lo - c) / d, (hi - c) / d
    return max(t_in, min(t0, t1)), min(t_out, max(t0, t1))


@numba.njit(cache=True)
def _ray_box(cx, cy, a, x0, y0, x1, y1):  # pragma: no cover (compiled)
    """(entry, exit) distances of the ray from (cx, cy) at angle ``a`` through the box;
    (-1, -1) where it misses it."""
    t_in, t_out = _slab(cx, math.cos(a), x0, x1, 0.0, 1e300)
    t_in, t_out = _slab(cy, math.sin(a), y0, y1, t_in, t_out)
    return (t_in, t_out) if t_in < t_out else (-1.0, -1.0)


@numba.njit(cache=True)
def _span(cx, cy, x0, y0, x1, y1):  # pragma: no cover (compiled)
    """The box's angular span (lo, hi) around (cx, cy), hi - lo < pi (the point is outside)."""
    mid = math.atan2((y0 + y1) / 2 - cy, (x0 + x1) / 2 - cx)
    lo, hi = 1e300, -1e300
    for x, y in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
        d = math.atan2(y - cy, x - cx) - mid
        d = (d + math.pi) % (2 * math.pi) - math.pi
        lo, hi = min(lo, d), max(hi, d)
    return mid + lo, mid + hi


@numba.njit(cache=True)
def _points(cx, cy, x0, y0, x1, y1, angle, dist):  # pragma: no cover (compiled)
    """Into ``angle`` / ``dist`` (8,): the box's corners and each side's point nearest the
    camera: with the wedge's rays, where a box's distance over a wedge has its extremes."""
    xs = (x0, x1, x0, x1, min(max(cx, x0), x1), min(max(cx, x0), x1), x0, x1)
    ys = (y0, y0, y1, y1, y0, y1, min(max(cy, y0), y1), min(max(cy, y0), y1))
    for i in range(8):
        angle[i] = math.atan2(ys[i] - cy, xs[i] - cx)
        dist[i] = math.hypot(xs[i] - cx, ys[i] - cy)


@numba.njit(cache=True)
def _hidden_pieces(cx, cy, cz, walls, pieces, bins):  # pragma: no cover (compiled)
    """(P,) bool: piece p lies behind walls in every bin its box touches (module doc)."""
    step = 2 * math.pi / bins
    two_pi = 2 * math.pi
    far = np.full(bins, np.inf)  # per bin: beyond this distance everything is hidden
    angle, dist = np.empty(8), np.empty(8)
    for w in range(walls.shape[0]):
        x0, y0, z0, x1, y1, z1 = walls[w]
        if not (z0 < cz < z1) or (x0 <= cx <= x1 and y0 <= cy <= y1):
            continue
        lo, hi = _span(cx, cy, x0, y0, x1, y1)
        b0 = int(math.ceil((lo + math.pi) / step))
        b1 = int(math.floor((hi + math.pi) / step))  # bins b0 .. b1 - 1 lie wholly inside
        if b1 <= b0:
            continue
        _points(cx, cy, x0, y0, x1, y1, angle, dist)
        e_prev = _ray_box(cx, cy, -math.pi + b0 * step, x0, y0, x1, y1)[1]
        for b in range(b0, b1):
            a0 = -math.pi + b * step
            e_next = _ray_box(cx, cy, a0 + step, x0, y0, x1, y1)[1]
            if e_prev >= 0.0 and e_next >= 0.0:  # else a boundary ray grazes past: not wholly covered
                d = max(e_prev, e_next)  # the far side's farthest point over the wedge
                for i in range(4):
                    if (angle[i] - a0) % two_pi <= step:
                        d = max(d, dist[i])
                k = b % bins
                far[k] = min(far[k], d)
            e_prev = e_next
    # a piece must lie within the height of the walls (floor to ceiling): only then is the
    # line of sight inside a wall where it crosses the wall's floor box
    z_lo, z_hi = -np.inf, np.inf
    for w in range(walls.shape[0]):
        z_lo, z_hi = max(z_lo, walls[w, 2]), min(z_hi, walls[w, 5])
    out = np.zeros(pieces.shape[0], np.bool_)
    for p in range(pieces.shape[0]):
        x0, y0, z0, x1, y1, z1 = pieces[p]
        if (x0 <= cx <= x1 and y0 <= cy <= y1) or z0 < z_lo or z1 > z_hi:
            continue
        lo, hi = _span(cx, cy, x0, y0, x1, y1)
        _points(cx, cy, x0, y0, x1, y1, angle, dist)
        b0 = int(math.floor((lo + math.pi) / step))
        e_prev = _ray_box(cx, cy, -math.pi + b0 * step, x0, y0, x1, y1)[0]
        hidden = True
        for b in range(b0, int(math.floor((hi + math.pi) / step)) + 1):
            a0 = -math.pi + b * step
            e_next = _ray_box(cx, cy, a0 + step, x0, y0, x1, y1)[0]
            near = np.inf  # the box's nearest point within the wedge
            if e_prev >= 0.0:
                near = e_prev
            if e_next >= 0.0:
                near = min(near, e_next)
            for i in range(8):
                if (angle[i] - a0) % two_pi <= step:
                    near = min(near, dist[i])
            e_prev = e_next
            if not near > far[b % bins]:
                hidden = False
                break
        out[p] = hidden
    return out
