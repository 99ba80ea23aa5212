"""Depth geometry shared by the Action Proposal Module and the explored map.

The :class:`~compassnav.sim.protocol.Simulator` camera is level (no pitch or roll) at
``camera_height`` above the agent's centre, as in habitat's ObjectNav agent. Then a
ray on the floor that leaves the agent's foot at angle theta (left positive) lies in a
vertical plane through the camera and projects to one image **column**,
``u = cx - fx * tan(theta)``, near rows at the bottom and the horizon at ``cy``.
VLMNav traces each ray along its projected image line (VLMNav ``_get_radial_distance``);
for a level camera that line is the column, so tracing a ray is reading a column of the
navigability mask bottom-up, which vectorises over all rays at once.
"""

from __future__ import annotations

import numpy as np

from compassnav.sim.types import CameraIntrinsics


def theta_to_column(thetas: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Continuous image column (pixel-edge units) of floor rays at ``thetas`` (left > 0)."""
    return intrinsics.cx - intrinsics.fx * np.tan(np.asarray(thetas, dtype=np.float64))


def column_to_theta(columns: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Ray angle (left > 0) of the floor ray seen in integer pixel column(s) ``columns``."""
    u = np.asarray(columns, dtype=np.float64) + 0.5
    return np.arctan((intrinsics.cx - u) / intrinsics.fx)


def sanitize_depth(depth: np.ndarray) -> np.ndarray:
    """float32 copy of ``depth`` with NaN, +-inf, zeros and negatives set to 0 (no return)."""
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim != 2:
        raise ValueError(f"depth must be a 2-D (H, W) array, got shape {d.shape}")
    return np.where(np.isfinite(d) & (d > 0.0), d, np.float32(0.0))


def navigable_columns(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    camera_height: float,
    columns: np.ndarray,
    height_tolerance: float,
) -> np.ndarray:
    """(H, K) bool: pixels of ``columns`` whose surface is floor (|height| < tolerance).

    A pixel at row v with z-depth D sees a point ``camera_height - D * (v + 0.5 - cy) / fy``
    above the floor (VLMNav ``depth_to_height``); pixels without a depth return are never
    navigable.
    """
    d = depth[:, columns]
    rows = np.arange(depth.shape[0], dtype=np.float32)[:, None]
    slope = (rows + np.float32(0.5) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy)
    height = np.float32(camera_height) - d * slope
    return (np.abs(height) < np.float32(height_tolerance)) & (d > 0.0)


def free_range_along_columns(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    camera_height: float,
    columns: np.ndarray,
    height_tolerance: float,
    window: int = 4,
    min_navigable: int = 3,
) -> np.ndarray:
    """(K,) furthest navigable floor distance (metres, horizontal) along each column.

    Follows VLMNav's trace: walk up the column from the bottom row; stop at the first
    ``window`` of pixels with fewer than ``min_navigable`` navigable ones (so single
    noisy pixels do not cut a ray); the ray's length is the horizontal distance of the
    last navigable pixel before the stop, read from its depth. A column whose bottom
    pixel is not floor has length 0 (an obstacle closer than the nearest visible floor).
    ``depth`` must be sanitised (:func:`sanitize_depth`).
    """
    columns = np.asarray(columns, dtype=np.int64)
    k = len(columns)
    if k == 0:
        return np.zeros(0, dtype=np.float64)
    h = depth.shape[0]
    nav = navigable_columns(depth, intrinsics, camera_height, columns, height_tolerance)[::-1]  # bottom-up
    win = min(window, h)
    csum = np.concatenate([np.zeros((1, k), dtype=np.int32), np.cumsum(nav, axis=0, dtype=np.int32)])
    win_sum = csum[win:] - csum[:-win]  # (h - win + 1, K): window starting at each index
    blocked = win_sum < min(min_navigable, win)
    any_blocked = blocked.any(axis=0)
    stop = np.where(any_blocked, np.argmax(blocked, axis=0), h - 1)
    # Last navigable index at or before the stop (the window before the stop guarantees one
    # exists unless the stop is at 0); without a blocked window: the topmost navigable pixel.
    idx = np.arange(h)[:, None]
    cand = np.where(nav & (idx <= stop[None, :]), idx, -1)
    last = cand.max(axis=0)
    ok = nav[0] & (last >= 0)
    rows = (h - 1) - np.maximum(last, 0)
    d = depth[rows, columns].astype(np.float64)
    lateral = (columns + 0.5 - intrinsics.cx) / intrinsics.fx
    rng = d * np.sqrt(1.0 + lateral * lateral)
    return np.where(ok, rng, 0.0)


def obstacle_ranges(
    depth: np.ndarray, intrinsics: CameraIntrinsics, columns: np.ndarray, free_ranges: np.ndarray
) -> np.ndarray:
    """(K,) horizontal distance to where each column's free floor ends (inf: no end seen).

    A column with free floor ends at its free range; a column blocked at the bottom row ends
    at the surface that bottom pixel sees (an obstacle nearer than the nearest visible
    floor); a column without any depth return gives no evidence (inf).
    """
    columns = np.asarray(columns, dtype=np.int64)
    lateral = (columns + 0.5 - intrinsics.cx) / intrinsics.fx
    bottom = depth[-1, columns].astype(np.float64) * np.sqrt(1.0 + lateral * lateral)
    return np.where(free_ranges > 0, free_ranges, np.where(bottom > 0, bottom, np.inf))


def corridor_limit(
    thetas: np.ndarray, ranges: np.ndarray, obs_thetas: np.ndarray, obs_ranges: np.ndarray, radius: float
) -> np.ndarray:
    """Ray lengths shortened so a disc of ``radius`` can travel them without touching an
    obstacle point seen in the image.

    Each column's obstacle point (range rho, angle phi) blocks ray theta if it lies within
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
