"""Exact geometry of the free-cell polygon: the numba kernels behind exact lookups.

The domain is the polygon through the free cell centres: the union of the closed squares
spanned by 2x2 blocks of free cell centres ("full squares"), plus the segments joining
4-adjacent free centres beside no full square (one-cell-wide corridors, which fmm also
marches along). Visibility is an exact walk over the lattice squares a segment crosses.

Lattice coordinates: x = continuous column, y = continuous row, cell centre (i, j) at (j, i).
``full[r, c]`` is True when the square spanned by the centres (r..r+1, c..c+1) is in the polygon.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from compassnav.sim.geodesic.params import PRECHECK_SPACING_CELLS


@numba.njit(cache=True, inline="always")
def _full_at(full: np.ndarray, r: int, c: int) -> bool:
    return 0 <= r < full.shape[0] and 0 <= c < full.shape[1] and full[r, c]


@numba.njit(cache=True)
def covered(full: np.ndarray, free: np.ndarray, x: float, y: float, tol: float) -> bool:
    """Whether lattice point (x, y) lies in the domain: the closed full squares, plus the
    segments joining 4-adjacent free cell centres (one-cell-wide corridors) and free centres."""
    rx = math.floor(x + 0.5)
    ry = math.floor(y + 0.5)
    on_x = abs(x - rx) <= tol
    on_y = abs(y - ry) <= tol
    if on_x and on_y:  # a lattice vertex: any of its four squares, or a free centre
        r, c = int(ry), int(rx)
        return _full_at(free, r, c)
    if on_y:  # on a horizontal lattice line: the square above or below, or a corridor edge
        r, c = int(ry), int(math.floor(x))
        return (
            _full_at(full, r - 1, c)
            or _full_at(full, r, c)
            or (_full_at(free, r, c) and _full_at(free, r, c + 1))
        )
    if on_x:
        r, c = int(math.floor(y)), int(rx)
        return (
            _full_at(full, r, c - 1)
            or _full_at(full, r, c)
            or (_full_at(free, r, c) and _full_at(free, r + 1, c))
        )
    return _full_at(full, int(math.floor(y)), int(math.floor(x)))


@numba.njit(cache=True)
def visible(full: np.ndarray, free: np.ndarray, px: float, py: float, qx: float, qy: float, tol: float) -> bool:
    """Whether the segment p-q lies in the polygon: every piece between consecutive lattice-line
    crossings is tested at its midpoint (pieces along a lattice line accept either side)."""
    dx = qx - px
    dy = qy - py
    length = math.hypot(dx, dy)
    if length <= tol:
        return covered(full, free, px, py, tol)
    # Cheap rejection first: points at halves, quarters, eighths... of the segment must be in
    # the domain; most segments that leave it cross an obstacle several cells wide.
    parts = 2
    while length / parts >= PRECHECK_SPACING_CELLS:
        for k in range(1, parts, 2):
            t = k / parts
            if not covered(full, free, px + t * dx, py + t * dy, tol):
                return False
        parts *= 2
    if dx > 0.0:
        kx, sx = math.floor(px) + 1.0, 1.0
    elif dx < 0.0:
        kx, sx = math.ceil(px) - 1.0, -1.0
    else:
        kx, sx = 0.0, 0.0
    if dy > 0.0:
        ky, sy = math.floor(py) + 1.0, 1.0
    elif dy < 0.0:
        ky, sy = math.ceil(py) - 1.0, -1.0
    else:
        ky, sy = 0.0, 0.0
    tx = (kx - px) / dx if sx != 0.0 else math.inf
    ty = (ky - py) / dy if sy != 0.0 else math.inf
    t_eps = tol / length
    t = 0.0
    while True:
        tn = min(tx, ty, 1.0)
        if tn - t > t_eps:
            tm = 0.5 * (t + tn)
            if not covered(full, free, px + tm * dx, py + tm * dy, tol):
                return False
        if tn >= 1.0:
            return True
        if tx <= tn:
            kx += sx
            tx = (kx - px) / dx
        if ty <= tn:
            ky += sy
            ty = (ky - py) / dy
        t = tn


@numba.njit(cache=True)
def visibility_matrix(full: np.ndarray, free: np.ndarray, xs: np.ndarray, ys: np.ndarray, tol: float) -> np.ndarray:
    """(K, K) mutual visibility of K lattice points."""
    k = len(xs)
    vis = np.zeros((k, k), dtype=np.bool_)
    for i in range(k):
        vis[i, i] = True
        for j in range(i + 1, k):
            if visible(full, free, xs[i], ys[i], xs[j], ys[j], tol):
                vis[i, j] = True
                vis[j, i] = True
    return vis


@numba.njit(cache=True)
def snap_into(
    full: np.ndarray, free: np.ndarray, xs: np.ndarray, ys: np.ndarray, reach: int, tol: float
):
    """Nearest domain point to each lattice point, among the full squares and corridor edges
    with a corner within ``reach`` cells of its own cell; the point itself if covered. (N,) x,
    y, and the snap distance (0 if covered, inf if nothing is that close)."""
    n = len(xs)
    ox = xs.copy()
    oy = ys.copy()
    dist = np.full(n, math.inf)
    for i in range(n):
        x, y = xs[i], ys[i]
        if covered(full, free, x, y, tol):
            dist[i] = 0.0
            continue
        own_r = int(math.floor(y + 0.5))
        own_c = int(math.floor(x + 0.5))
        for r in range(own_r - reach - 1, own_r + reach + 1):
            for c in range(own_c - reach - 1, own_c + reach + 1):
                # The square (r..r+1, c..c+1), else its lower and left edges if corridors.
                for kind in range(3):
                    if kind == 0:
                        if not _full_at(full, r, c):
                            continue
                        x1, y1 = float(c + 1), float(r + 1)
                    elif kind == 1:
                        if not (_full_at(free, r, c) and _full_at(free, r, c + 1)):
                            continue
                        x1, y1 = float(c + 1), float(r)
                    else:
                        if not (_full_at(free, r, c) and _full_at(free, r + 1, c)):
                            continue
                        x1, y1 = float(c), float(r + 1)
                    px = min(max(x, float(c)), x1)
                    py = min(max(y, float(r)), y1)
                    d = math.sqrt((px - x) ** 2 + (py - y) ** 2)
                    if d < dist[i]:
                        dist[i], ox[i], oy[i] = d, px, py
    return ox, oy, dist


@numba.njit(cache=True)
def first_visible(
    full: np.ndarray,
    free: np.ndarray,
    qx: np.ndarray,
    qy: np.ndarray,
    guide: np.ndarray,
    ax: np.ndarray,
    ay: np.ndarray,
    ad: np.ndarray,
    rel: float,
    absolute: float,
    tol: float,
) -> np.ndarray:
    """(N,) ``min |q - a| + D(a)`` over anchors visible from q, taken as the first visible one
    in ascending key order among keys within the guide band; NaN where none is (lattice units)."""
    n = len(qx)
    out = np.full(n, np.nan)
    keys = np.empty(len(ax))
    idx = np.empty(len(ax), dtype=np.int64)
    for i in range(n):
        g = guide[i]
        if not math.isfinite(g):
            continue
        lo = g * (1.0 - rel) - absolute
        hi = g * (1.0 + rel) + absolute
        m = 0
        for a in range(len(ax)):
            # lo <= |q - a| + D(a) <= hi, compared on squares first (no square root per anchor).
            reach = hi - ad[a]
            if reach < 0.0:
                continue
            ex = ax[a] - qx[i]
            ey = ay[a] - qy[i]
            d2 = ex * ex + ey * ey
            if d2 > reach * reach:
                continue
            k = math.sqrt(d2) + ad[a]
            if k >= lo:
                keys[m] = k
                idx[m] = a
                m += 1
        if m == 0:
            continue
        order = np.argsort(keys[:m])
        for o in order:
            a = idx[o]
            if visible(full, free, qx[i], qy[i], ax[a], ay[a], tol):
                out[i] = keys[o]
                break
    return out


@numba.njit(cache=True)
def dijkstra_dense(d0: np.ndarray, vis: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Shortest distances over a dense visibility graph from per-node start values ``d0``."""
    k = len(d0)
    dist = d0.copy()
    done = np.zeros(k, dtype=np.bool_)
    for _ in range(k):
        best, u = math.inf, -1
        for v in range(k):
            if not done[v] and dist[v] < best:
                best, u = dist[v], v
        if u < 0:
            break
        done[u] = True
        for v in range(k):
            if not done[v] and vis[u, v]:
                cand = best + math.sqrt((xs[u] - xs[v]) ** 2 + (ys[u] - ys[v]) ** 2)
                if cand < dist[v]:
                    dist[v] = cand
    return dist
