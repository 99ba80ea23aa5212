"""Configuration of Compass-Data generation and distillation, with the paper's values.

One :class:`GenDataConfig` describes a whole run (simulator, the decision loop,
backtracking, the greedy policy, filters, encoding, sharding); it is stored in the manifest, and a resumed
run must present the same one. What the simulator defines is set only in ``sim:`` (turn and
forward-step sizes, agent radius, success distance): the agent reads it from the simulator. Parallelism (workers, Ray) is *not* part of it: it never
changes the data.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.data.filters import FilterConfig
from compassnav.decision.config import GreedyPolicyConfig
from compassnav.endpoint.config import EndpointConfig
from compassnav.rollout.runner import RolloutConfig
from compassnav.rollout.stop_rule import MIN_GOAL_PIXELS
from compassnav.sim.config import SimConfig


class BacktrackConfig(StrictModel):
    """Paper App. C.2: where "multiple actions have nearly equal A* distances, or ...
    the decision certainty is below a threshold of 0.1", record the state and later
    return to it to take the alternative."""

    enabled: bool = True
    certainty_threshold: float = Field(0.1, ge=0.0, le=1.0, description="g_t below this is ambiguous (paper: 0.1)")
    distance_tolerance: float = Field(
        0.25, ge=0.0, description="candidates within this many metres of the best tie with it (one forward step)"
    )
    max_branches_per_episode: int = Field(3, ge=0, le=64, description="alternative trajectories per episode")
    max_depth: int = Field(1, ge=1, le=4, description="1 = branch only off the greedy trajectory")


class StopSampleConfig(StrictModel):
    """The Stop Agent's training samples (paper §4, Appendix stop prompts): at each recorded
    decision, and where a kept trajectory ends by the oracle's stop, the stop prompt on the
    raw view, labelled by the oracle stop (1: within the success distance with a goal
    instance visible, :func:`~compassnav.rollout.stop_rule.oracle_stops`, the rule of
    evaluation's oracle Stop Agent). Positives are rare (one
    at most per trajectory end), so all are kept and the negatives of each unit are
    subsampled, seeded by (run seed, unit), to ``negatives_per_positive`` per positive."""

    enabled: bool = Field(True, description="write stop-*.parquet shards beside the RFT shards")
    negatives_per_positive: float | None = Field(
        1.0, ge=0.0,
        description="negatives kept per positive in each unit (a unit without a positive keeps none); "
        "None = keep every negative",
    )
    min_goal_pixels: int = Field(
        MIN_GOAL_PIXELS, ge=1,
        description="the label's oracle stop: goal pixels that make it visible (evaluation's min_goal_pixels default)",
    )


class GenDataConfig(StrictModel):
    task: Literal["objectnav", "iin"] = "objectnav"
    split: Literal["train", "val", "test"] = "train"
    episodes_per_scene: int = Field(
        4, ge=1, le=1000, description="unit u runs episode u % k of scene u // k (houses are cached per worker)"
    )
    scene_offset: int = Field(0, ge=0, description="first scene index of the split to use")
    episodes_file: str | None = Field(None, description="habitat-style json.gz episodes; unit u = its u-th episode")
    keep_failed: bool = Field(False, description="also write trajectories that never reached the goal")
    image_format: Literal["png", "jpeg"] = Field(
        "jpeg",
        description="encoding of sample images: jpeg is ~15x faster to write, png is lossless "
        "(benchmarks/README.md, 'GenData')",
    )
    png_compress_level: int = Field(1, ge=0, le=9, description="zlib level of png images")
    jpeg_quality: int = Field(95, ge=1, le=100, description="JPEG quality; 95 keeps arrow numbers crisp")
    units_per_shard: int = Field(8, ge=1, le=10_000, description="episodes per parquet shard (also the resume granularity)")
    sim: SimConfig = SimConfig()
    rollout: RolloutConfig = Field(RolloutConfig(), description="the decision loop: APM, explored map, budget")
    backtracking: BacktrackConfig = BacktrackConfig()
    greedy: GreedyPolicyConfig = Field(
        GreedyPolicyConfig(),
        description="the oracle-greedy step choice (decision.greedy), the same rule `compassnav decide` runs",
    )
    filters: FilterConfig = FilterConfig()
    stop_samples: StopSampleConfig = Field(
        StopSampleConfig(), description="the Stop Agent's samples (stop-*.parquet), balanced and counted"
    )
    max_single_choice_samples: int | None = Field(
        None, ge=0,
        description="most samples per trajectory where only the turn-around is offered (the label is then "
        "trivial); None = keep all (they are counted in the manifest and stats either way)",
    )


class TeacherConfig(EndpointConfig):
    """The teacher VLM endpoint for SFT distillation (paper §3.2: QVQ-72B acting as the
    policy). Any OpenAI-compatible ``/chat/completions`` server works (vLLM, SGLang...);
    the connection, retry and sampling settings are the endpoint layer's
    (:class:`~compassnav.endpoint.config.EndpointConfig`)."""

    model: str = Field("Qwen/QVQ-72B-Preview", description="model name sent with each request")
    malformed_retries: int = Field(1, ge=0, le=10, description="re-asks when the answer is not <answer>k</answer>")
