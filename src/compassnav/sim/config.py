"""Simulator configuration. The camera and the agent's body come from a named view
profile (``VIEW_PROFILES``: the authors' decision view by default, or habitat's ObjectNav
benchmark); steps, turns and the success distance follow the paper (Appendix B)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, Field, model_validator

from compassnav.config import StrictModel
from compassnav.sim.types import Camera, CameraIntrinsics

VIEW_PROFILES: dict[str, dict[str, dict[str, object]]] = {
    # The authors' decision view (their Navigation/ config; docs/architecture.md, "The
    # decision view"): the model was trained and evaluated on this camera.
    "compassnav": {
        "camera": {"width": 1920, "height": 1080, "hfov_deg": 131.0, "height_m": 1.5, "pitch_rad": -0.45},
        "agent": {"radius": 0.17, "allow_sliding": True},
    },
    # habitat-lab's ObjectNav HM3D benchmark camera (objectnav_hm3d.yaml), for comparisons.
    "habitat-objectnav": {
        "camera": {"width": 640, "height": 480, "hfov_deg": 79.0, "height_m": 0.88, "pitch_rad": 0.0},
        "agent": {"radius": 0.18, "allow_sliding": False},
    },
}
"""Named view profiles: the camera and agent values each one sets. Both move 0.25 m and
turn 30 deg (the field defaults). A profile fills only the fields a config leaves out;
``camera.width`` / ``camera.height`` come from the profile divided by ``camera.res_factor``."""

DEFAULT_PROFILE = "compassnav"
"""The decision view by default: the authors' (docs/architecture.md, "The decision view")."""

ViewProfile = Literal["compassnav", "habitat-objectnav"]

FurnitureSource = Literal["auto", "catalog", "primitives"]
MIN_MODEL_TRIANGLES = 100  # below this a chair is no longer a chair
"""What furnishes the procedural houses (``HouseConfig.furniture``). The default stays
``primitives`` for now: the catalog changes every house, so every dataset digest."""

_DEFAULT_CAMERA = VIEW_PROFILES[DEFAULT_PROFILE]["camera"]
_DEFAULT_AGENT = VIEW_PROFILES[DEFAULT_PROFILE]["agent"]

MAX_PITCH_RAD = math.pi / 2
"""|pitch| below straight down / up: beyond it the camera would look backwards."""


class CameraConfig(StrictModel):
    width: int = Field(_DEFAULT_CAMERA["width"], ge=16, le=4096, description="image width, px (authors: 1920 / res_factor; habitat ObjectNav: 640)")
    height: int = Field(_DEFAULT_CAMERA["height"], ge=16, le=4096, description="image height, px (authors: 1080 / res_factor; habitat ObjectNav: 480)")
    hfov_deg: float = Field(_DEFAULT_CAMERA["hfov_deg"], gt=10.0, lt=170.0, description="horizontal FOV, degrees (authors: 131; habitat ObjectNav: 79)")
    height_m: float = Field(_DEFAULT_CAMERA["height_m"], gt=0.05, lt=2.5, description="camera height above the floor, metres (authors: 1.5; habitat ObjectNav: 0.88)")
    pitch_rad: float = Field(
        _DEFAULT_CAMERA["pitch_rad"], gt=-MAX_PITCH_RAD, lt=MAX_PITCH_RAD,
        description="camera tilt, radians, negative = down (authors: -0.45; habitat ObjectNav: 0, level)",
    )
    res_factor: int = Field(
        1, ge=1, le=64, description="the profile's image size is divided by this (authors' res_factor: 1); "
        "explicit width/height are taken as given",
    )

    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(self.width, self.height, math.radians(self.hfov_deg))

    def camera(self) -> Camera:
        """The camera value type the renderers and the decision layer share."""
        return Camera(self.intrinsics(), self.height_m, self.pitch_rad)

    @model_validator(mode="after")
    def _floor_in_view(self) -> CameraConfig:
        lowest = self.camera().lowest_ray_angle
        if lowest <= 0.0:
            raise ValueError(
                f"pitch_rad ({self.pitch_rad}) with hfov_deg ({self.hfov_deg}) at {self.width}x{self.height} "
                f"leaves the floor out of view: the bottom image edge looks {math.degrees(-lowest):.1f} deg "
                "above the horizon"
            )
        return self


class AgentConfig(StrictModel):
    radius: float = Field(_DEFAULT_AGENT["radius"], gt=0.0, lt=1.0, description="agent radius, metres (authors: 0.17; habitat ObjectNav: 0.18)")
    forward_step: float = Field(0.25, gt=0.0, le=2.0, description="MOVE_FORWARD length (paper: 0.25 m)")
    turn_deg: float = Field(30.0, gt=0.0, le=180.0, description="TURN_LEFT/RIGHT angle (paper: 30 deg)")
    allow_sliding: bool = Field(
        _DEFAULT_AGENT["allow_sliding"],
        description="slide along walls on a blocked step; on in the authors' setup and habitat-sim's global "
        "default, off in habitat's ObjectNav benchmark (a blocked step stops at the wall)",
    )


def _section(value: object) -> dict[str, object] | None:
    """A config section as the dict of the fields it sets explicitly (None: not a section)."""
    if isinstance(value, BaseModel):
        return value.model_dump(exclude_unset=True)
    return dict(value) if isinstance(value, dict) else None


_SECTIONS: dict[str, type[StrictModel]] = {"camera": CameraConfig, "agent": AgentConfig}


def apply_profile(data: dict[str, object]) -> dict[str, object]:
    """``data`` (a SimConfig's input) with its profile's camera and agent values filled in
    under the explicit ones; image size = the profile's // ``res_factor`` unless given.
    A section given as a model stays a model (pydantic validates dicts, but on assignment
    it keeps what this returns). An unknown profile is left for field validation to refuse
    (naming ``profile``)."""
    profile = data.get("profile", DEFAULT_PROFILE)
    if not isinstance(profile, str) or profile not in VIEW_PROFILES:
        return data
    out = dict(data)
    for name, values in VIEW_PROFILES[profile].items():
        raw = out.get(name, {})
        given = _section(raw)
        if given is None:
            continue  # not a mapping: field validation names it
        merged = {**values, **given}
        if name == "camera":
            factor = given.get("res_factor", 1)
            if isinstance(factor, int) and factor >= 1:
                for key in ("width", "height"):
                    if key not in given:
                        merged[key] = int(values[key]) // factor
        out[name] = _SECTIONS[name].model_validate(merged) if isinstance(raw, BaseModel) else merged
    return out


class HouseConfig(StrictModel):
    min_rooms: int = Field(3, ge=3, le=10, description="fewest rooms per house (issue: 3)")
    max_rooms: int = Field(10, ge=3, le=10, description="most rooms per house (issue: 10)")
    wall_height: float = Field(2.6, gt=1.5, le=5.0, description="ceiling height, metres")
    wall_thickness: float = Field(0.12, gt=0.02, le=0.5, description="interior wall thickness, metres")
    door_width: float = Field(1.0, ge=0.6, le=2.5, description="door gap width, metres")
    furniture: FurnitureSource = Field(
        "primitives",
        description="what furnishes the houses: 'catalog' = the installed Sweet Home 3D models (issue 19; "
        "an error naming the folder where absent), 'primitives' = the procedural boxes and cylinders, "
        "'auto' = the catalog where installed, else the primitives",
    )
    model_triangles: int | None = Field(
        1500, ge=MIN_MODEL_TRIANGLES,
        description="level of detail of the catalog models: each is simplified once (texture-preserving quadric "
        "edge collapse, pymeshlab) to at most about this many triangles and cached on disk; null = the artists' full "
        "meshes (a median of 7.4k, up to 128k: ~380k a house, 4x the frame time)",
    )

    openings: bool = Field(
        True,
        description="catalog houses only: a front door and windows from the catalog in the exterior walls where no "
        "piece hides them (procedural/openings.py; the grids are the same either way); false = plain walls",
    )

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
    goal_image_hfov_deg: float = Field(
        79.0, gt=10.0, lt=170.0,
        description="IIN goal photo: the central crop a camera of this horizontal FOV sees from the goal pose "
        "(habitat's 79 deg; at the authors' 131 deg the instance is too small to recognise)",
    )

    @model_validator(mode="after")
    def _band_ordered(self) -> EpisodeConfig:
        if self.min_geodesic_m >= self.max_geodesic_m:
            raise ValueError(
                f"min_geodesic_m ({self.min_geodesic_m}) must be below max_geodesic_m ({self.max_geodesic_m})"
            )
        return self


class SimConfig(StrictModel):
    """The simulator. ``profile`` names the view (camera + agent body, ``VIEW_PROFILES``);
    any camera or agent field set explicitly wins over it, and ``model_dump`` gives the
    resolved values (so a dataset manifest records the view it was made with)."""

    profile: ViewProfile = Field(
        DEFAULT_PROFILE,
        frozen=True,  # resolved into camera/agent when the config is built: set it there
        description="view profile: 'compassnav' = the authors' decision view (1.5 m, pitch -0.45 rad, "
        "131 deg, 1920x1080 / res_factor, radius 0.17 m, sliding on); 'habitat-objectnav' = habitat's "
        "ObjectNav benchmark (0.88 m, level, 79 deg, 640x480, radius 0.18 m, sliding off)",
    )
    backend: str = Field(
        "procedural",
        pattern=r"^(procedural|habitat|glb|[A-Za-z_][\w.]*:[A-Za-z_]\w*)$",
        description="'procedural' (the embedded houses), 'glb' (scene folders in HM3D v0.2's layout under "
        "sim.scene_dir), 'habitat' (habitat-sim), or 'package.module:Factory' "
        "for any other backend: Factory(SimConfig) returns a Simulator (an import path travels to worker "
        "processes and Ray tasks)",
    )
    scene_dir: str | None = Field(
        None, description="sim.backend=glb: the folder holding <split>/<scene folder>/<id>.glb, <id>.semantic.glb "
        "and <id>.semantic.txt (HM3D v0.2's layout, as 'compassnav sim export-scene' writes it)",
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

    @model_validator(mode="before")
    @classmethod
    def _resolve_profile(cls, data: object) -> object:
        return apply_profile(data) if isinstance(data, dict) else data

    @model_validator(mode="after")
    def _camera_above_body(self) -> SimConfig:
        if self.camera.height_m < self.agent.radius:
            raise ValueError(
                f"camera.height_m ({self.camera.height_m}) is below agent.radius ({self.agent.radius}): "
                "the camera would sit inside the agent's body"
            )
        return self
