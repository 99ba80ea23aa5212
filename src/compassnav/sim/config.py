"""Simulator configuration. Defaults follow habitat's ObjectNav HM3D task config
(``objectnav_hm3d.yaml``) and the paper (success distance 1 m, Appendix B)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from compassnav.config import StrictModel
from compassnav.sim.types import CameraIntrinsics


class CameraConfig(StrictModel):
    width: int = Field(640, ge=16, le=4096, description="image width (habitat ObjectNav: 640)")
    height: int = Field(480, ge=16, le=4096, description="image height (habitat ObjectNav: 480)")
    hfov_deg: float = Field(79.0, gt=10.0, lt=170.0, description="horizontal FOV (habitat ObjectNav: 79)")
    height_m: float = Field(0.88, gt=0.05, lt=2.5, description="camera height above floor (habitat ObjectNav: 0.88)")

    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(self.width, self.height, math.radians(self.hfov_deg))


class AgentConfig(StrictModel):
    radius: float = Field(0.18, gt=0.0, lt=1.0, description="agent radius (habitat ObjectNav: 0.18 m)")
    forward_step: float = Field(0.25, gt=0.0, le=2.0, description="MOVE_FORWARD length (paper: 0.25 m)")
    turn_deg: float = Field(30.0, gt=0.0, le=180.0, description="TURN_LEFT/RIGHT angle (paper: 30 deg)")
    allow_sliding: bool = Field(
        False,
        description="slide along walls on a blocked step; habitat-sim's global default is on, "
        "its ObjectNav benchmark turns it off (a blocked step stops at the wall)",
    )


class HouseConfig(StrictModel):
    min_rooms: int = Field(3, ge=3, le=10, description="fewest rooms per house (issue: 3)")
    max_rooms: int = Field(10, ge=3, le=10, description="most rooms per house (issue: 10)")
    wall_height: float = Field(2.6, gt=1.5, le=5.0, description="ceiling height, metres")
    wall_thickness: float = Field(0.12, gt=0.02, le=0.5, description="interior wall thickness, metres")
    door_width: float = Field(1.0, ge=0.6, le=2.5, description="door gap width, metres")

    @model_validator(mode="after")
    def _rooms_ordered(self) -> HouseConfig:
        if self.min_rooms > self.max_rooms:
            raise ValueError(f"min_rooms ({self.min_rooms}) must not exceed max_rooms ({self.max_rooms})")
        return self


class EpisodeConfig(StrictModel):
    min_geodesic_m: float = Field(1.5, ge=0.0, description="shortest start-to-goal geodesic (habitat: 1 m)")
    max_geodesic_m: float = Field(30.0, gt=0.0, description="longest start-to-goal geodesic (habitat: 30 m)")
    view_point_radius: float = Field(1.0, gt=0.0, description="view points lie within this of the object (paper: 1 m)")
    max_view_points_per_object: int = Field(200, ge=1, description="subsample view points above this")

    @model_validator(mode="after")
    def _band_ordered(self) -> EpisodeConfig:
        if self.min_geodesic_m >= self.max_geodesic_m:
            raise ValueError(
                f"min_geodesic_m ({self.min_geodesic_m}) must be below max_geodesic_m ({self.max_geodesic_m})"
            )
        return self


class SimConfig(StrictModel):
    backend: str = Field(
        "procedural",
        pattern=r"^(procedural|habitat|[A-Za-z_][\w.]*:[A-Za-z_]\w*)$",
        description="'procedural' (the embedded houses), 'habitat' (habitat-sim), or 'package.module:Factory' "
        "for any other backend: Factory(SimConfig) returns a Simulator (an import path travels to worker "
        "processes and Ray tasks)",
    )
    renderer: Literal["auto", "gl", "ray"] = Field(
        "auto", description="gl = moderngl EGL; ray = embree; auto = gl, falling back to ray with a warning"
    )
    camera: CameraConfig = CameraConfig()
    agent: AgentConfig = AgentConfig()
    house: HouseConfig = HouseConfig()
    episodes: EpisodeConfig = EpisodeConfig()
    grid_cell: float = Field(0.05, gt=0.005, le=0.5, description="navigable-grid cell, metres (FACTS: 5 cm -> 0.9% FMM error)")
    success_distance: float = Field(1.0, gt=0.0, description="success radius to the nearest view point (paper: 1 m)")
