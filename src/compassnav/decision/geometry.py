"""Depth geometry shared by the Action Proposal Module and the explored map.

The camera (:class:`~compassnav.sim.types.Camera`) sits ``height`` above the agent's
centre, looking along the heading, tilted by ``pitch`` (the authors' view: 1.5 m, -0.45 rad).
A floor ray leaving the agent's foot at angle theta (left positive) is a 3-D line, so it
projects to an image **line**: it runs from the foot's projection (below the image for the
usual views) up to its vanishing point on the horizon row, ``u(v) = u_V + (v - v_H) c``
with ``u_V = cx - fx tan(theta) / cos(pitch)`` and ``c = -tan(theta) sin(pitch) fx / fy``.
For a level camera ``c = 0``: the line is the column ``cx - fx tan(theta)``.

VLMNav traces each ray along its projected image line (``_get_radial_distance``), one
sample per pixel along the line's major axis. :func:`trace_rays` does the same for all
rays at once: an (S, K) array of sample pixels, bottom-up, gathered from the depth image,
so a frame costs a few hundred thousand lookups whatever its resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from compassnav.sim.types import Camera

_EPS = 1e-12  # a line slope below this is a column (level camera)


def sanitize_depth(depth: np.ndarray) -> np.ndarray:
    """float32 copy of ``depth`` with NaN, +-inf, zeros and negatives set to 0 (no return)."""
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim != 2:
        raise ValueError(f"depth must be a 2-D (H, W) array, got shape {d.shape}")
    return np.where(np.isfinite(d) & (d > 0.0), d, np.float32(0.0))


def depth_image(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """``depth`` as float32 (no copy when it already is), or ValueError unless it is the
    (H, W) image of ``camera``. Bad values stay: :func:`free_ranges` reads only its sample
    pixels and treats NaN, inf, 0 and negatives there as no return (never floor), so a
    frame costs no pass over the whole image."""
    d = np.asarray(depth, dtype=np.float32)
    k = camera.intrinsics
    if d.ndim != 2 or d.shape != (k.height, k.width):
        raise ValueError(f"depth shape {d.shape} does not match the camera's {k.height}x{k.width} image")
    return d


def ray_lines(camera: Camera, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u_V, c)`` per floor ray: its image line is ``u(v) = u_V + (v - v_H) * c``."""
    k = camera.intrinsics
    t = np.tan(np.asarray(thetas, dtype=np.float64))
    return k.cx - k.fx * t / math.cos(camera.pitch), -t * math.sin(camera.pitch) * k.fx / k.fy


def bottom_edge_thetas(camera: Camera, columns: np.ndarray) -> np.ndarray:
    """Angle (left > 0) of the floor ray through the bottom image edge at integer pixel
    ``columns``' centres: the rays the explored map and the agent-width check scan. For
    a level camera this is ``atan((cx - u) / fx)``, the column's own ray."""
    k = camera.intrinsics
    xc = (np.asarray(columns, dtype=np.float64) + 0.5 - k.cx) / k.fx
    up = -(k.height - k.cy) / k.fy  # the bottom edge's up-offset (negative: below the axis)
    forward = math.cos(camera.pitch) - up * math.sin(camera.pitch)
    return np.arctan(-xc / forward)


@dataclass(frozen=True)
class RayTrace:
    """Sample pixels of K floor rays along their image lines, bottom-up, with what the
    navigability test needs precomputed (a trace depends only on the camera and the rays,
    so :func:`trace_rays` caches it and a frame pays only for the depth lookups).

    ``rows`` / ``cols`` are (S, K) integer pixels and ``flat`` their index into the
    flattened image; sample i of ray k is real when ``valid[i, k]`` (``i < count[k]``:
    rays have different lengths in the image; 0 = not in view). A sample with z-depth D
    sees a surface ``height + D * slope`` above the floor (:meth:`Camera.height_slope`)."""

    rows: np.ndarray
    cols: np.ndarray
    count: np.ndarray
    flat: np.ndarray
    slope: np.ndarray
    valid: np.ndarray

    def select(self, keep: np.ndarray) -> RayTrace:
        """The trace of the rays where ``keep`` (a bool mask over K) is true."""
        return RayTrace(*(a[:, keep] if a.ndim == 2 else a[keep] for a in (
            self.rows, self.cols, self.count, self.flat, self.slope, self.valid)))


TRACE_CACHE_SIZE = 16
"""Traces kept per process: the APM's rays, its agent-width scan and the explored map's fan
for a few cameras."""


def trace_rays(camera: Camera, thetas: np.ndarray, margin: float = 0.0) -> RayTrace:
    """Sample each floor ray's image line where it lies inside the image and at least
    ``margin`` pixels from the left and right edges, one sample per pixel step along the
    line's major axis (VLMNav), starting at the bottom edge (or at the foot, if in view)."""
    key = tuple(np.asarray(thetas, dtype=np.float64).tolist())
    return _trace(camera, key, float(margin))


@lru_cache(maxsize=TRACE_CACHE_SIZE)
def _trace(camera: Camera, thetas_key: tuple[float, ...], margin: float) -> RayTrace:
    k = camera.intrinsics
    h, w = k.height, k.width
    thetas = np.asarray(thetas_key, dtype=np.float64)
    u_v, c = ray_lines(camera, thetas)
    v_h = camera.horizon_v
    a = u_v - v_h * c  # u(v) = a + c v
    bottom = float(h)
    if camera.pitch < 0.0:  # the foot's projection, when it falls inside the image
        bottom = min(bottom, k.cy - k.fy / math.tan(camera.pitch))
    lo_u, hi_u = max(margin, 0.0), w - margin
    flat = np.abs(c) < _EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        v1, v2 = (lo_u - a) / c, (hi_u - a) / c
    inside = (a >= lo_u) & (a < hi_u)
    v_lo = np.where(flat, np.where(inside, 0.0, np.inf), np.maximum(np.minimum(v1, v2), 0.0))
    v_hi = np.where(flat, np.where(inside, bottom, -np.inf), np.minimum(np.maximum(v1, v2), bottom))
    step = np.where(flat, 1.0, np.minimum(1.0, 1.0 / np.maximum(np.abs(c), _EPS)))
    count = np.where(v_hi > v_lo, np.floor((v_hi - v_lo) / step + 1e-9), 0.0).astype(np.int64)
    s = int(count.max()) if len(count) else 0
    i = np.arange(s, dtype=np.float64)[:, None]
    v = np.where(np.isfinite(v_hi), v_hi, 0.0)[None, :] - (i + 0.5) * step[None, :]
    u = a[None, :] + c[None, :] * v
    rows = np.clip(np.floor(v), 0, h - 1).astype(np.int64)
    cols = np.clip(np.floor(u), 0, w - 1).astype(np.int64)
    # camera.point_height(row + 0.5, D) = height + D * slope, in float32 as the image
    slope = camera.height_slope(rows.astype(np.float32) + np.float32(0.5), np.float32)
    valid = np.arange(s)[:, None] < count[None, :]
    trace = RayTrace(rows, cols, count, rows * w + cols, slope.astype(np.float32), valid)
    for arr in (trace.rows, trace.cols, trace.count, trace.flat, trace.slope, trace.valid):
        arr.setflags(write=False)  # shared through the cache
    return trace


def horizontal_range(camera: Camera, rows: np.ndarray, cols: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Ground-plane distance from the agent's centre of the surfaces seen at pixel
    centres ``(rows, cols)`` with z-depths ``depth``."""
    p = camera.unproject(np.asarray(cols) + 0.5, np.asarray(rows) + 0.5, np.asarray(depth, dtype=np.float64))
    return np.hypot(p[..., 0], p[..., 1])


class FreeRanges(NamedTuple):
    """Per traced ray, metres on the ground plane: ``free`` floor length, the distance of
    the obstacle its first sample sees (``entry``; 0 = that sample sees floor, nothing, or
    the ray is not in view), and
    ``open`` = the floor was still free where the ray left the view (no obstacle seen)."""

    free: np.ndarray
    entry: np.ndarray
    open: np.ndarray


def free_ranges(
    depth: np.ndarray,
    camera: Camera,
    trace: RayTrace,
    height_tolerance: float,
    window: int,
    min_navigable: int,
) -> FreeRanges:
    """:class:`FreeRanges` of each traced ray.

    ``free`` follows VLMNav's trace: walk the ray's samples from the bottom; a sample is
    floor when its surface lies within ``height_tolerance`` of the floor (VLMNav
    ``depth_to_height`` with the camera's pitch); stop at the first ``window`` of samples
    with fewer than ``min_navigable`` floor ones (single noisy pixels do not cut a ray);
    the length is the distance of the last floor sample before the stop. A ray whose
    first sample is not floor (an obstacle nearer than the nearest visible floor), or
    that has fewer than ``window`` samples in view, has length 0.
    Bad depth values (NaN, inf, 0, negative) are no return. The three thresholds are the
    caller's config fields (``ActionProposalConfig`` for the APM, ``ExploredMapConfig`` for
    the explored map; both default to VLMNav's 0.2 m, 4 and 3).
    """
    k = trace.count.shape[0]
    if k == 0 or trace.rows.shape[0] == 0:
        return FreeRanges(np.zeros(k), np.zeros(k), np.zeros(k, dtype=bool))
    s = trace.rows.shape[0]
    d = depth.reshape(-1).take(trace.flat)
    d = np.where(np.isfinite(d) & (d > 0.0), d, np.float32(0.0))  # no return (sanitize_depth)
    height = np.float32(camera.height) + d * trace.slope  # Camera.point_height, slope precomputed
    nav = (np.abs(height) < np.float32(height_tolerance)) & (d > 0.0) & trace.valid
    win = min(window, s)
    counts = nav.view(np.int8)
    win_sum = counts[: s - win + 1].copy()  # (s - win + 1, K): floor samples in each window
    for j in range(1, win):
        win_sum += counts[j : s - win + 1 + j]
    starts = np.arange(s - win + 1)[:, None]
    blocked = (win_sum < min(min_navigable, win)) & (starts <= (trace.count - win)[None, :])
    ended = blocked.any(axis=0)
    stop = np.where(ended, np.argmax(blocked, axis=0), trace.count - 1)
    idx = np.arange(s, dtype=np.int32)[:, None]
    last = np.where(nav & (idx <= stop[None, :]), idx, np.int32(-1)).max(axis=0)
    ok = nav[0] & (last >= 0) & (trace.count >= win)
    pick = np.maximum(last, 0)
    cols = np.arange(k)
    free = horizontal_range(camera, trace.rows[pick, cols], trace.cols[pick, cols], d[pick, cols])
    first = horizontal_range(camera, trace.rows[0], trace.cols[0], d[0])
    entry = np.where((trace.count > 0) & (d[0] > 0.0) & ~nav[0], first, 0.0)
    return FreeRanges(np.where(ok, free, 0.0), entry, ok & ~ended)


def obstacle_ranges(ranges: FreeRanges) -> np.ndarray:
    """(K,) ground distance to where each ray's free floor ends (inf: no end seen).

    A ray with free floor ends at its free range, unless it was still free where it left
    the view (the pitched camera's wide rays leave at the image side: no evidence); a ray
    blocked at its first sample ends at the surface that sample sees (an obstacle nearer
    than the nearest visible floor); a ray without a depth return there gives no evidence.
    """
    free, entry = ranges.free, ranges.entry
    ends = np.where(ranges.open, np.inf, free)
    return np.where(free > 0, ends, np.where(entry > 0, entry, np.inf))


def corridor_limit(
    thetas: np.ndarray, ranges: np.ndarray, obs_thetas: np.ndarray, obs_ranges: np.ndarray, radius: float
) -> np.ndarray:
    """Ray lengths shortened so a disc of ``radius`` can travel them without touching an
    obstacle point seen in the image.

    Each scan ray's obstacle point (range rho, angle phi) blocks ray theta if it lies within
    ``radius`` of the ray: lateral offset ``l = rho sin(phi - theta)``; the disc centre must
    stop ``sqrt(radius^2 - l^2)`` before the point's along-ray distance. A line-ray APM
    (VLMNav) ignores the agent's width and proposes moves that graze door frames.
    """
    if radius <= 0.0 or len(thetas) == 0:
        return np.asarray(ranges, dtype=np.float64)
    fin = np.isfinite(obs_ranges)
    rho, phi = obs_ranges[fin][None, :], obs_thetas[fin][None, :]
    delta = phi - np.asarray(thetas, dtype=np.float64)[:, None]
    lat = rho * np.sin(delta)
    along = rho * np.cos(delta)
    hit = (np.abs(lat) < radius) & (along > 0.0)
    stop = np.where(hit, along - np.sqrt(np.maximum(radius * radius - lat * lat, 0.0)), np.inf)
    limit = stop.min(axis=1) if stop.shape[1] else np.full(len(thetas), np.inf)
    return np.clip(np.minimum(ranges, limit), 0.0, None)
