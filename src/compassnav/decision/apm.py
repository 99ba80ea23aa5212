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
    thetas: np.ndarray, radii: np.ndarray, unexplored: np.ndarray, spacing: tuple[float, float]
) -> np.ndarray:
    """Indices of the final set A_final (paper's two greedy steps), left to right.

    ``radii`` are already clipped; ``spacing`` is (theta_delta, theta_Delta)
    (:meth:`ActionProposalConfig.spacing`). Greedy order is longest first (VLMNav seeds its
    sweep with the longest unexplored action), ties broken by the smaller |theta|.
    """
    chosen: list[int] = []
    keys = np.lexsort((np.abs(thetas), -radii))  # primary: -r, secondary: |theta|
    _greedy(keys[unexplored[keys]], thetas, chosen, spacing[0])
    _greedy(keys[~unexplored[keys]], thetas, chosen, spacing[1])
    idx = np.asarray(chosen, dtype=np.int64)
    return idx[np.argsort(-thetas[idx], kind="stable")]


def default_arrow_thetas(hfov: float, config: ActionProposalConfig) -> np.ndarray:
    """The authors' default arrows, left to right: +-``fallback_outer`` x HFOV/2 and
    +-``fallback_inner_deg`` for a camera of horizontal FOV ``hfov`` radians (offered when the
    APM finds nothing navigable, and after the Stop Agent's first "yes")."""
    outer = config.fallback_outer * hfov / 2.0
    inner = math.radians(config.fallback_inner_deg)
    return np.array([outer, inner, -inner, -outer])


def _unexplored(pose: Pose, thetas: np.ndarray, probe: np.ndarray, explored_map: ExploredMap | None) -> np.ndarray:
    """e_i = 1 where the action's destination region (``probe`` metres along it) is unexplored;
    without a map every action counts as unexplored."""
    if explored_map is None or len(thetas) == 0:
        return np.ones(len(thetas), dtype=bool)
    yaw = pose.yaw + thetas
    pts = np.stack([pose.x + probe * np.cos(yaw), pose.y + probe * np.sin(yaw)], axis=1)
    return ~explored_map.is_explored(pts)


def propose(
    depth: np.ndarray,
    camera: Camera,
    pose: Pose,
    explored_map: ExploredMap | None = None,
    config: ActionProposalConfig | None = None,
) -> list[Candidate]:
    """Candidate actions for one frame: ``[turn-around (id 0), 1, ..., n]``; with nothing
    navigable, the default arrows as 1..4 (``fallback_arrows``) or only id 0.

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
    unexplored = _unexplored(pose, thetas, cfg.explore_probe_factor * raw, explored_map)
    out = [turn_around_candidate(pose)]  # the agent's own cell: explored by definition
    chosen = select_actions(thetas, radii, unexplored, cfg.spacing(camera.intrinsics.hfov))
    if len(chosen) == 0 and cfg.fallback_arrows:
        thetas = default_arrow_thetas(camera.intrinsics.hfov, cfg)
        radii = np.full(len(thetas), cfg.fallback_r)
        unexplored = _unexplored(pose, thetas, cfg.explore_probe_factor * radii, explored_map)
        chosen = np.arange(len(thetas))
    for k, i in enumerate(chosen, start=1):
        action = PolarAction(float(radii[i]), float(thetas[i]))
        out.append(Candidate(k, action, action.landing(pose), not bool(unexplored[i])))
    return out


def perceive(depth: np.ndarray, camera: Camera, pose: Pose, explored_map: ExploredMap,
             config: ActionProposalConfig) -> list[Candidate]:
    """One decision's perception: mark the frame's floor explored, then propose candidates
    (``config`` resolved for the agent's radius, :meth:`ActionProposalConfig.for_agent`)."""
    explored_map.update(depth, camera, pose)
    return propose(depth, camera, pose, explored_map, config)
