"""The HTTP API's request and reply bodies (strict: unknown fields and wrong types are a
422 naming the field, never a traceback)."""

from __future__ import annotations

import math
import re
from typing import Literal

from pydantic import Field, field_validator

from compassnav.config import StrictModel
from compassnav.sim.config import CameraConfig

ARTICLES = ("a", "an", "the", "some", "my")
INSTRUCTION_PREFIX = re.compile(
    r"^\s*(please\s+)?(find|go\s+to|navigate\s+to|walk\s+to|move\s+to|look\s+for|search\s+for|locate|get\s+to)"
    r"\s+((a|an|the|some|my)(\s+|$))?", re.IGNORECASE)


def goal_from_instruction(instruction: str) -> str:
    """The goal object of an instruction: "find the chair" -> "chair" (the paper's relay
    forwards the instruction; the prompts name the goal)."""
    goal = INSTRUCTION_PREFIX.sub("", instruction).strip().rstrip(".!?").strip()
    if not goal or goal.lower() in ARTICLES:  # "find the." leaves "the"
        raise ValueError(f"no goal object in the instruction {instruction!r}")
    return goal


class CameraSpec(StrictModel):
    """A robot camera; any field left out takes the server's default (the compassnav profile)."""

    width: int | None = Field(None, ge=16, le=4096)
    height: int | None = Field(None, ge=16, le=4096)
    hfov_deg: float | None = Field(None, gt=10.0, lt=170.0)
    height_m: float | None = Field(None, gt=0.05, lt=2.5)
    pitch: float | None = Field(None, description="radians, negative = down")

    def resolve(self, default: CameraConfig) -> CameraConfig:
        """The camera config with this spec's fields over ``default`` (validated: the floor
        must be in view)."""
        given = {"width": self.width, "height": self.height, "hfov_deg": self.hfov_deg,
                 "height_m": self.height_m, "pitch_rad": self.pitch}
        data = {**default.model_dump(), **{k: v for k, v in given.items() if v is not None}}
        return CameraConfig(**data)


class OracleEpisode(StrictModel):
    split: Literal["train", "val", "test"] = "val"
    index: int = Field(0, ge=0, description="episode index of the split, numbered as `eval run`, `decide` and "
                       "`sim-robot` number them (compassnav.sim.episodes.split_episode)")
    id: str | None = Field(None, min_length=1, max_length=200, description="an episode id (SCENE:TASK:SEED:J, as "
                           "episodes.jsonl names it) instead of split and index")


class SessionRequest(StrictModel):
    task: Literal["objectnav", "iin"] = "objectnav"
    goal: str | None = Field(None, min_length=1, description="goal category, e.g. chair")
    instruction: str | None = Field(None, min_length=1, description="free text, e.g. 'find the chair'")
    goal_image: str | None = Field(None, description="IIN: base64 JPEG or PNG of the goal instance")
    camera: CameraSpec = CameraSpec()
    oracle_episode: OracleEpisode | None = None


MAX_POSE_M = 10_000.0
"""Odometry farther than 10 km from its origin is a broken odometry source, not a robot."""


class Pose3(StrictModel):
    """Odometry pose of one frame."""

    pose: tuple[float, float, float] = Field(description="[x, y, yaw]: metres and radians, yaw CCW from +x")
    return_image: bool = Field(False, description="also return the annotated image (base64 PNG)")

    @field_validator("pose")
    @classmethod
    def _finite(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError("pose values must be finite numbers")
        if max(abs(v[0]), abs(v[1])) > MAX_POSE_M:
            raise ValueError(f"pose x, y must be within {MAX_POSE_M:.0f} m of the odometry origin")
        return v


class Action(StrictModel):
    r: float
    theta: float


class CandidateOut(StrictModel):
    id: int
    r: float
    theta: float


class StepReply(StrictModel):
    step: int
    stop: bool
    candidate_id: int = Field(description="the chosen id; -2 STOP, -3 the default move (invalid answer), -1 escape")
    action: Action
    primitives: list[Literal["move_forward", "turn_left", "turn_right"]]
    response: str
    stop_response: str
    invalid: bool
    default_arrows: bool
    candidates: list[CandidateOut]
    image_png: str | None = None


class SessionReply(StrictModel):
    session_id: str
    task: str
    goal: str
    episode_id: str | None = None  # an oracle session's simulator episode
    camera: dict[str, float | int]
    agent: dict[str, float]
    expires_in_s: float
