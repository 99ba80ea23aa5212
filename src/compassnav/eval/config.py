"""Configuration of an evaluation run (what ``compassnav eval run`` resolves and records).

Parallelism (workers, Ray) and ``resume`` are not part of it: they never change the
per-episode results. The policy and Stop Agent are given as spec strings
(:mod:`compassnav.policy.spec`); the endpoint settings under ``openai:`` apply to both
when they are endpoints.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from compassnav.config import StrictModel
from compassnav.decision.config import GreedyPolicyConfig
from compassnav.eval.measures import HABITAT_OBJECTNAV_SUCCESS_DISTANCE, Scoring
from compassnav.policy.history import HISTORY_TEMPLATE_VERSION, HistoryConfig
from compassnav.policy.local import LocalConfig
from compassnav.policy.openai import OpenAIConfig
from compassnav.policy.rules import EpisodeRules
from compassnav.policy.spec import PolicySpec, StopSpec
from compassnav.policy.stop import MIN_GOAL_PIXELS
from compassnav.rollout.runner import RolloutConfig
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import EPISODES_PER_SCENE


class ArtifactConfig(StrictModel):
    frames: bool = Field(True, description="write each decision's raw and annotated frames (JPEG), as the authors' step logs")
    explored_map: bool = Field(True, description="also write each decision's explored map (as the authors' step logs)")
    frame_max_width: int = Field(960, ge=64, le=4096, description="frames wider than this are downscaled when written")
    jpeg_quality: int = Field(90, ge=1, le=100)
    video: bool = Field(True, description="an animated GIF of the episode's annotated frames")
    video_width: int = Field(320, ge=64, le=1920, description="GIF frame width")
    video_fps: float = Field(2.0, gt=0.0, le=30.0)
    trajectory_map: bool = Field(True, description="a top-down map of the path, decisions, goals and outcome")


class EvalConfig(StrictModel):
    task: Literal["objectnav", "iin"] = "objectnav"
    split: Literal["train", "val", "test"] = "val"
    episodes_per_scene: int = Field(EPISODES_PER_SCENE, ge=1, le=1000,
                                    description="episode u is episode u % k of scene u // k (sim.episodes.split_episode)")
    scene_offset: int = Field(0, ge=0, description="first scene index of the split")
    episodes_file: str | None = Field(None, description="habitat-style json.gz episodes (their scenes must be in `split`)")
    seed: int = Field(0, ge=0, description="episode sampling and random-policy seed")
    policy: PolicySpec = Field("oracle", description="oracle | random | forward | first | longest | openai:URL[#MODEL] | local:DIR")
    stop: StopSpec = Field("oracle", description="oracle | never | openai:URL[#MODEL] | local:DIR")
    openai: OpenAIConfig = OpenAIConfig()
    local: LocalConfig | None = Field(None, description="local checkpoint settings (path comes from the spec)")
    min_goal_pixels: int = Field(MIN_GOAL_PIXELS, ge=1, description="oracle stop: goal pixels that make it visible")
    history: HistoryConfig = HistoryConfig()
    history_template_version: str = HISTORY_TEMPLATE_VERSION
    rules: EpisodeRules = EpisodeRules()
    scoring: Scoring = Field(
        "paper",
        description="paper: success = STOP with min(geodesic, Euclidean) to the nearest goal view point below "
        "sim.success_distance, STOP costs no step (paper App. 'Standard Benchmarks and Tasks', the authors' code); "
        "habitat: habitat-lab's ObjectNav Success/SPL/DistanceToGoal(VIEW_POINTS), geodesic only, STOP counted "
        "as a step, success radius habitat_success_distance (habitat/tasks/nav/nav.py, habitat/core/env.py). "
        "eval.measures has both in full")
    habitat_success_distance: float = Field(
        HABITAT_OBJECTNAV_SUCCESS_DISTANCE, gt=0.0,
        description="scoring=habitat only: success radius in metres of geodesic to the nearest view point "
        "(habitat-lab habitat/config/habitat/task/objectnav.yaml: 0.1); the paper's scoring and the episode "
        "sampler keep sim.success_distance; the oracle Stop Agent stops by this rule under habitat scoring")
    sim: SimConfig = SimConfig()
    rollout: RolloutConfig = RolloutConfig()
    greedy: GreedyPolicyConfig = Field(
        GreedyPolicyConfig(), description="the oracle policy's step rule on live episodes (decision.greedy, as GenData)")
    artifacts: ArtifactConfig = ArtifactConfig()

    @model_validator(mode="after")
    def _scoring_needs_stop(self) -> EvalConfig:
        if self.scoring == "habitat" and self.rules.lenient:
            raise ValueError("scoring 'habitat' requires STOP (habitat-lab's Success): it cannot be combined with "
                             "rules.lenient (--lenient, the authors' code)")
        return self
