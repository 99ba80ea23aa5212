"""Action Proposal Module (paper Appendix C.1, following VLMNav).

From one depth image the APM proposes a few polar actions that are safe (they end on
floor the camera sees as free), visually distinct (angular spacing) and biased towards
new territory (explored-map check):

1. navigability: a pixel is floor when its unprojected height is within
   ``height_tolerance`` of the floor;
2. ``num_rays`` floor rays over ``ray_fov_factor`` x HFOV; each ray's length is the
   furthest navigable distance along it (:mod:`compassnav.decision.geometry`),
   shortened so the agent's disc (``agent_radius``, the simulated agent's) clears every obstacle seen next to
   the ray (an addition to VLMNav: its line rays graze door frames; 0 turns it off);
3. radius clip ``r <- min(clip_factor * r, r_max)``, drop ``r < r_min``;
4. greedy selection, longest first: unexplored actions (e_i = 1) at least
   ``theta_delta`` apart, then explored ones (e_i = 0) at least ``theta_Delta`` from
   everything already chosen (the paper's two set-builder equations);
5. ids 1..n from left to right (VLMNav numbers arrows in angle order), id 0 = turn
   around always present; with no navigable action only id 0 is offered.

Rays are traced only along the image lines they project to (columns for a level camera,
lines fanning out from the foot for the authors' pitched one), so the whole module reads
a few hundred thousand depth pixels, not the whole image (timings: benchmarks/bench_apm.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from compassnav.decision.actions import Candidate, PolarAction, turn_around_candidate
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.geometry import (
    bottom_edge_thetas,
    corridor_limit,
    depth_image,
    free_ranges,
    obstacle_ranges,
    trace_rays,
)
from compassnav.sim.types import Camera, Pose


@dataclass(frozen=True)
class RayCast:
    """The dense initial set A_initial: one entry per ray that lands in the image."""

    thetas: np.ndarray  # (K,) radians, left positive
    ranges: np.ndarray  # (K,) furthest navigable distance, metres (0 = blocked)
    columns: np.ndarray  # (K,) image column where each ray enters the image (its trace's first sample)


def cast_rays(depth: np.ndarray, camera: Camera, config: ActionProposalConfig) -> RayCast:
    """Trace ``num_rays`` floor rays along their image lines and return the ones in view
    (at least ``edge_margin`` x width from the side edges)."""
    d = depth_image(depth, camera)
    k = camera.intrinsics
    half = config.ray_fov_factor * k.hfov / 2.0
    thetas = np.linspace(-half, half, config.num_rays)
    thetas = thetas[np.abs(thetas) < math.pi / 2 - 1e-6]  # behind the camera plane: never visible
    trace = trace_rays(camera, thetas, config.edge_margin * k.width)
    seen = trace.count >= min(config.window, k.height)  # too short a line in view: no evidence
    thetas, trace = thetas[seen], trace.select(seen)
    ranges = free_ranges(d, camera, trace, config.height_tolerance, config.window, config.min_navigable).free
    if config.clearance > 0.0 and len(thetas):
        scan = np.unique(np.linspace(0, k.width - 1, config.corridor_columns).round().astype(np.int64))
        scan_thetas = bottom_edge_thetas(camera, scan)
        scan = free_ranges(
            d, camera, trace_rays(camera, scan_thetas), config.height_tolerance, config.window, config.min_navigable
        )
        ranges = corridor_limit(thetas, ranges, scan_thetas, obstacle_ranges(scan), config.clearance)
    columns = trace.cols[0] if trace.rows.shape[0] else np.zeros(0, dtype=np.int64)
    return RayCast(thetas, ranges, columns)


def _greedy(order: np.ndarray, thetas: np.ndarray, chosen: list[int], spacing: float) -> None:
    """Append indices from ``order`` whose angle is >= ``spacing`` from every chosen one."""
    for i in order:
        if all(abs(thetas[i] - thetas[j]) >= spacing - 1e-9 for j in chosen):
            chosen.append(int(i))


def select_actions(
    thetas: np.ndarray, radii: np.ndarray, unexplored: np.ndarray, config: ActionProposalConfig
) -> np.ndarray:
    """Indices of the final set A_final (paper's two greedy steps), left to right.

    ``radii`` are already clipped. Greedy order is longest first (VLMNav seeds its sweep
    with the longest unexplored action), ties broken by the smaller |theta|.
    """
    chosen: list[int] = []
    keys = np.lexsort((np.abs(thetas), -radii))  # primary: -r, secondary: |theta|
    _greedy(keys[unexplored[keys]], thetas, chosen, config.theta_delta)
    _greedy(keys[~unexplored[keys]], thetas, chosen, config.theta_Delta)
    idx = np.asarray(chosen, dtype=np.int64)
    return idx[np.argsort(-thetas[idx], kind="stable")]


def propose(
    depth: np.ndarray,
    camera: Camera,
    pose: Pose,
    explored_map: ExploredMap | None = None,
    config: ActionProposalConfig | None = None,
) -> list[Candidate]:
    """Candidate actions for one frame: ``[turn-around (id 0), 1, ..., n]``.

    ``explored_map`` is read, not written; update it with this frame first (VLMNav marks
    the frame before classifying) so that "explored" means "seen within 2 m, now or
    before". Without a map every action counts as unexplored. Bad depth values (NaN,
    inf, 0) are no-return pixels; a depth array of the wrong shape raises ValueError.
    """
    cfg = config or ActionProposalConfig()
    rays = cast_rays(depth, camera, cfg)
    radii = np.minimum(cfg.clip_factor * rays.ranges, cfg.r_max)  # paper: r <- min(2/3 r, r_max) ...
    keep = (radii >= cfg.r_min) & (radii > 0.0)  # ... then drop r < r_min (and blocked rays)
    thetas, raw, radii = rays.thetas[keep], rays.ranges[keep], radii[keep]
    if explored_map is not None and len(thetas):
        probe = cfg.explore_probe_factor * raw
        yaw = pose.yaw + thetas
        pts = np.stack([pose.x + probe * np.cos(yaw), pose.y + probe * np.sin(yaw)], axis=1)
        unexplored = ~explored_map.is_explored(pts)
    else:
        unexplored = np.ones(len(thetas), dtype=bool)
    out = [turn_around_candidate(pose)]  # the agent's own cell: explored by definition
    for k, i in enumerate(select_actions(thetas, radii, unexplored, cfg), start=1):
        action = PolarAction(float(radii[i]), float(thetas[i]))
        out.append(Candidate(k, action, action.landing(pose), not bool(unexplored[i])))
    return out
