"""Configuration of the navigation server (what ``compassnav serve`` resolves).

One typed model: the policy and Stop Agent specs, the decision rules (the paper's values
by default, as in evaluation), the default camera and agent body of a session (the
``compassnav`` view profile), and the limits that keep a public-facing server safe. The
bearer token is not part of it: it comes from ``--token`` or ``COMPASSNAV_TOKEN`` and is
never written anywhere.
"""

from __future__ import annotations

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.decision.config import ActionProposalConfig, ExploredMapConfig, GreedyPolicyConfig
from compassnav.policy.history import HistoryConfig
from compassnav.policy.local import LocalConfig
from compassnav.policy.openai import OpenAIConfig
from compassnav.policy.rules import EpisodeRules
from compassnav.policy.spec import PolicySpec, StopSpec
from compassnav.policy.stop import MIN_GOAL_PIXELS
from compassnav.sim.config import SimConfig

TOKEN_ENV = "COMPASSNAV_TOKEN"
"""Environment variable holding the bearer token (``--token`` wins)."""


class LimitsConfig(StrictModel):
    """What one client may ask of the server (requests beyond them get a 4xx/503, never a crash)."""

    max_body_bytes: int = Field(32 * 1024 * 1024, ge=1024, description="largest request body (a 1920x1080 PNG pair "
                                "is ~6 MB; bodies beyond this get 413 before they are read)")
    max_image_pixels: int = Field(3840 * 2160, ge=256, description="largest image (width x height) decoded: the "
                                  "header is checked before any pixel is decompressed (decompression bombs)")
    max_sessions: int = Field(32, ge=1, le=100_000, description="open sessions; creating one more gets 503")
    session_ttl_s: float = Field(600.0, gt=0.0, description="a session unused this long expires (404 afterwards)")
    queue_wait_s: float = Field(0.5, ge=0.0, le=60.0, description="how long a step waits for a free slot before "
                                "its 503 (a short queue: without it a client that just missed a slot waits a whole "
                                "Retry-After while others take the slots)")
    max_concurrent_steps: int = Field(16, ge=1, le=1024, description="steps computed at once; one more waits up to "
                                      "queue_wait_s, then gets 503 "
                                      "with Retry-After")
    retry_after_s: int = Field(1, ge=0, le=3600, description="Retry-After of a 503")
    step_timeout_s: float = Field(60.0, gt=0.0, description="a step (policy and Stop Agent calls included) that takes "
                                  "longer gets 504 and closes its session: its state is no longer the client's")
    explored_map_size_m: float = Field(
        50.0, gt=2.0, le=500.0, description="side of a session's square explored map, centred on its first pose "
        "(VLMNav: 50 m; at 100 px/m a 5000 x 5000 raster, 25 MB)")
    max_goal_chars: int = Field(200, ge=1, le=10_000, description="longest goal or instruction text")
    header_timeout_s: float = Field(10.0, gt=0.0, le=600.0, description="a connection that has not sent a whole "
                                    "request head this long after opening (or after its first byte of a next "
                                    "request) is closed: idle and slow-header sockets cannot pile up")
    body_timeout_s: float = Field(60.0, gt=0.0, le=3600.0, description="a request body not received in full this "
                                  "long after its head is dropped (a 6 MB frame pair on a slow Wi-Fi link takes "
                                  "a few seconds)")


class ServeOpenAIConfig(OpenAIConfig):
    """The endpoint settings of a server: as evaluation's, but without the answer cache by
    default (a robot's frames never repeat, and one that stands still must be asked anew).
    A subclass, not ``OpenAIConfig(cache=False)`` as the field's default: any ``openai.*``
    override builds the section anew from its class defaults, which turned the cache on."""

    cache: bool = Field(False, description="reuse the answer of an identical earlier request (off on a server)")


class ServeConfig(StrictModel):
    """The navigation server: who decides, under which rules, for which camera."""

    policy: PolicySpec = Field("forward", description="random | forward | openai:URL[#MODEL] | local:DIR; oracle only "
                        "beside a simulator (oracle_sim)")
    stop: StopSpec = Field("never", description="never | openai:URL[#MODEL] | local:DIR; oracle only beside a simulator")
    seed: int = Field(0, ge=0, description="random policy seed (reseeded per session id)")
    openai: ServeOpenAIConfig = Field(ServeOpenAIConfig(), description="endpoint settings of openai: specs (no answer "
                                      "cache by default: a robot's frames never repeat)")
    local: LocalConfig | None = Field(None, description="local checkpoint settings (path comes from the spec)")
    history: HistoryConfig = HistoryConfig()
    rules: EpisodeRules = EpisodeRules()
    apm: ActionProposalConfig = ActionProposalConfig()
    explored_map: ExploredMapConfig = ExploredMapConfig()
    sim: SimConfig = Field(SimConfig(), description="a session's default camera (camera:) and the robot's body "
                           "(agent: radius, turn and step sizes); with oracle_sim, the simulator served")
    oracle_sim: bool = Field(False, description="start a simulator beside the server and accept sessions on its "
                             "episodes (oracle_episode): the oracle policy and stop are offered only then (tests, "
                             "the simulated robot loop), never for a real robot")
    greedy: GreedyPolicyConfig = Field(GreedyPolicyConfig(), description="the oracle policy's step rule (as GenData)")
    min_goal_pixels: int = Field(MIN_GOAL_PIXELS, ge=1, description="oracle stop: goal pixels that make it visible")
    limits: LimitsConfig = LimitsConfig()

    def needs_simulator(self) -> bool:
        return "oracle" in (self.policy, self.stop)
