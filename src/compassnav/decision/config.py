"""Every configuration of the decision layer, with the paper's and VLMNav's values.

One place for the decision space's settings (docs/architecture.md, "Layers"): the Action Proposal Module
(paper App. C.1, following VLMNav), the explored map, and the oracle-greedy choice rule
(App. C.2). Each field says what it is and where its default comes from; results of
tuning live in ``benchmarks/README.md``. What belongs to the simulated agent (radius,
turn and step sizes, success distance) is never repeated here: it is read from the
simulator (``sim.kinematics.config``, ``sim.success_distance``).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from compassnav.config import StrictModel
from compassnav.sim.config import AgentConfig


class ActionProposalConfig(StrictModel):
    """APM parameters, named after the paper's symbols, defaulting to VLMNav's config."""

    num_rays: int = Field(60, ge=2, le=2000, description="rays cast (VLMNav num_theta: 60)")
    ray_fov_factor: float = Field(
        1.5, gt=0.0, le=4.0,
        description="rays span this x HFOV (VLMNav: 1.5); rays that fall outside the image are dropped",
    )
    height_tolerance: float = Field(
        0.2, gt=0.0, le=2.0, description="navigable if |height - floor| < this (VLMNav navigability_height_threshold: 0.2 m)"
    )
    clip_factor: float = Field(2.0 / 3.0, gt=0.0, le=1.0, description="r <- min(clip_factor r, r_max) (paper App. C.1: 2/3; VLMNav clip_frac 0.66)")
    r_max: float = Field(1.7, gt=0.0, le=10.0, description="r_max, metres (VLMNav max_action_dist: 1.7)")
    r_min: float = Field(0.75, ge=0.0, le=10.0, description="drop actions with r < r_min, metres (VLMNav filter_thresh: 0.75)")
    theta_delta: float | None = Field(
        None, gt=0.0, lt=math.pi,
        description="theta_delta: min spacing between unexplored actions, rad; None = unexplored_spacing x "
        "min_angle with min_angle = HFOV in degrees / spacing_ratio read as radians (VLMNav and the authors' "
        "code: 0.9 x 131/360 = 0.33 rad at the authors' view)",
    )
    theta_Delta: float | None = Field(
        None, gt=0.0, lt=math.pi,
        description="theta_Delta > theta_delta: min spacing of explored actions from all chosen, rad; None = "
        "explore_bias x min_angle (VLMNav: 4 x 131/360 = 1.46 rad at the authors' view)",
    )
    spacing_ratio: float = Field(360.0, gt=0.0, description="min_angle = HFOV (deg) / spacing_ratio, in rad (VLMNav spacing_ratio: 360)")
    unexplored_spacing: float = Field(0.9, gt=0.0, description="theta_delta = this x min_angle (VLMNav / authors' code: 0.9)")
    explore_bias: float = Field(4.0, gt=0.0, description="theta_Delta = this x min_angle (VLMNav explore_bias: 4)")
    fallback_arrows: bool = Field(
        True,
        description="when no navigable action is proposed, offer the authors' four default arrows instead of "
        "only the turn-around (VLMNav / authors' code)",
    )
    fallback_r: float = Field(1.5, gt=0.0, le=10.0, description="length of the default arrows, metres (authors: 1.5)")
    fallback_outer: float = Field(
        0.7, gt=0.0, lt=1.0, description="outer default arrows at +-this x HFOV/2 (authors: 0.7)",
    )
    fallback_inner_deg: float = Field(11.5, gt=0.0, lt=90.0, description="inner default arrows at +-this, degrees (authors: 11.5)")
    explore_probe_factor: float = Field(
        0.8, gt=0.0, le=1.0,
        description="e_i is read at this fraction of the unclipped ray length, the action's destination region (VLMNav e_i_scaling: 0.8)",
    )
    edge_margin: float = Field(
        0.04, ge=0.0, lt=0.5,
        description="rays within this fraction of the image width from the left/right edge are dropped so every arrow can be drawn (VLMNav image_edge_threshold: 0.04)",
    )
    agent_radius: float | None = Field(
        None, ge=0.0, le=1.0,
        description="rays are shortened so a disc of this radius fits along them; None = the simulated agent's "
        "radius (sim.agent.radius, filled in by for_agent); 0 = VLMNav's line rays, which graze door frames",
    )
    corridor_columns: int = Field(160, ge=2, le=4096, description="image columns sampled for the agent-width check")
    window: int = Field(4, ge=1, le=64, description="ray trace stops at the first window of this many pixels ... (VLMNav: 4)")
    min_navigable: int = Field(3, ge=1, le=64, description="... with fewer than this many navigable pixels (VLMNav: <= 2 stops)")

    def spacing(self, hfov: float) -> tuple[float, float]:
        """(theta_delta, theta_Delta) for a camera of horizontal FOV ``hfov`` radians: the
        explicit values, or VLMNav's min_angle rule."""
        min_angle = math.degrees(hfov) / self.spacing_ratio  # VLMNav: degrees / ratio, read as radians
        delta = self.theta_delta if self.theta_delta is not None else self.unexplored_spacing * min_angle
        big = self.theta_Delta if self.theta_Delta is not None else self.explore_bias * min_angle
        if not big > delta:
            raise ValueError(f"theta_Delta ({big}) must exceed theta_delta ({delta})")
        return delta, big

    def for_agent(self, radius: float) -> ActionProposalConfig:
        """This config with ``agent_radius`` resolved to the simulated agent's ``radius``
        (unless set explicitly)."""
        return self if self.agent_radius is not None else self.model_copy(update={"agent_radius": float(radius)})

    @property
    def clearance(self) -> float:
        """The disc radius the rays clear: ``agent_radius``, or the default agent's when unresolved."""
        return self.agent_radius if self.agent_radius is not None else AgentConfig().radius

    @model_validator(mode="after")
    def _paper_orderings(self) -> ActionProposalConfig:
        """The paper's relations: explored actions are spaced wider than unexplored ones
        (theta_Delta > theta_delta), and an action can be kept at all (r_min <= r_max)."""
        if self.theta_delta is not None and self.theta_Delta is not None and not self.theta_Delta > self.theta_delta:
            raise ValueError(f"theta_Delta ({self.theta_Delta}) must exceed theta_delta ({self.theta_delta})")
        if self.theta_delta is None and self.theta_Delta is None and not self.explore_bias > self.unexplored_spacing:
            raise ValueError(f"theta_Delta > theta_delta needs explore_bias ({self.explore_bias}) > "
                             f"unexplored_spacing ({self.unexplored_spacing})")
        if self.r_min > self.r_max:
            raise ValueError(f"r_min ({self.r_min}) must not exceed r_max ({self.r_max}): every action would be dropped")
        if self.min_navigable > self.window:
            raise ValueError(f"min_navigable ({self.min_navigable}) must not exceed window ({self.window})")
        return self


class ExploredMapConfig(StrictModel):
    """The explored map (paper App. C.1): its raster, its range, and the floor trace that
    finds the observed floor (VLMNav's, the same rule as the APM's rays)."""

    px_per_m: float = Field(100.0, gt=1.0, le=1000.0, description="map resolution (VLMNav map_scale: 100 px/m)")
    max_range: float = Field(2.0, gt=0.0, le=20.0, description="observed floor within this range is explored (paper App. C.1: 2 m)")
    num_columns: int = Field(64, ge=4, le=4096, description="image columns traced per frame to build the explored fan")
    height_tolerance: float = Field(0.2, gt=0.0, le=2.0, description="floor if |height| below this (VLMNav: 0.2 m)")
    window: int = Field(4, ge=1, le=64, description="a fan ray stops at the first window of this many pixels ... (VLMNav: 4)")
    min_navigable: int = Field(3, ge=1, le=64, description="... with fewer than this many floor pixels (VLMNav: <= 2 stops)")

    @model_validator(mode="after")
    def _window_holds_the_floor(self) -> ExploredMapConfig:
        if self.min_navigable > self.window:
            raise ValueError(f"min_navigable ({self.min_navigable}) must not exceed window ({self.window})")
        return self


class GreedyPolicyConfig(StrictModel):
    """The oracle-greedy choice rule (``greedy:`` in a GenData config).

    Primary criterion, always: "the action with the shortest distance" (App. C.2), scored
    at the point each action really reaches. Pure shortest-distance greedy stalls on the
    embedded simulator: Algorithm 1 turns in whole 30-degree steps, so the agent ends up to
    30 degrees off the ray the APM checked and rests against door jambs where every arrow is
    blocked, and with the goal beside it, outside the view cone, it oscillates. The fields
    below are the smallest departures that fix this, each a documented deviation from the
    paper; ``choose_by_reached=False, visit_penalty=0, escape="none"`` is the pure rule.
    The measurements behind the defaults are in ``benchmarks/README.md`` ("Oracle-greedy
    policy").
    """

    choose_by_reached: bool = Field(
        True, description="score the point each action really reaches (dry run), not its nominal landing point"
    )
    collision_penalty: float = Field(
        0.0, ge=0.0, description="metres added to an action whose dry run stops at a wall before its last step"
    )
    visit_penalty: float = Field(
        0.5, ge=0.0, description="metres added per earlier decision position within visit_radius of the reached point: "
        "a tie-breaker that makes loops dearer each round and stops blocked arrows tying with real moves",
    )
    visit_radius: float = Field(
        0.5, gt=0.0, description="metres within which an earlier decision position counts as visited",
    )
    escape: Literal["polar", "primitive", "none"] = Field(
        "polar",
        description="dead-end escape: 'polar' = an r_min move along the best of the 360/turn_deg headings, "
        "scored with the visit penalty; 'primitive' = 1..escape_max_forward_steps steps along any turned "
        "heading, only if strictly closer; 'none' = never (the paper's rule)",
    )
    escape_trigger: Literal["stall", "turn_twice"] = Field(
        "stall",
        description="when to escape: 'stall' = the chosen candidate brings no progress after escape_after "
        "decisions without progress; 'turn_twice' = the best option is a second turn-around in a row",
    )
    escape_after: int = Field(
        1, ge=1, le=100, description="consecutive no-progress decisions before escaping",
    )
    min_progress: float = Field(
        0.05, ge=0.0, description="metres of goal-distance decrease that count as progress (one 5 cm grid cell)",
    )
    escape_max_forward_steps: int = Field(
        4, ge=1, le=40, description="'primitive' escape: longest move tried, in forward steps",
    )
