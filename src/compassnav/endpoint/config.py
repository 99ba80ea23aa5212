"""The settings every chat endpoint shares: where it is, which model, how long to wait and
how often to retry, how to sample. The teacher (:class:`compassnav.data.config.TeacherConfig`)
and the ``openai`` policy (:class:`compassnav.policy.openai.OpenAIConfig`) extend it with
what only they need, so neither copies the other's fields."""

from __future__ import annotations

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.prompts.answers import MAX_RESPONSE_TOKENS


class EndpointConfig(StrictModel):
    """An OpenAI-compatible ``/chat/completions`` server (vLLM, SGLang, a hosted API)."""

    url: str = Field("http://127.0.0.1:8000/v1", description="base URL; /chat/completions is appended")
    model: str = Field("default", description="model name sent with each request")
    api_key_env: str = Field("OPENAI_API_KEY", description="environment variable holding the key, if any")
    timeout_s: float = Field(120.0, gt=0.0, description="per-request timeout")
    retries: int = Field(3, ge=0, le=20, description="retries on timeouts, connection errors, 429 and 5xx")
    backoff_s: float = Field(1.0, ge=0.0, description="first retry delay, doubled each time")
    temperature: float = Field(0.0, ge=0.0, le=2.0, description="sampling temperature (evaluation: greedy)")
    max_tokens: int = Field(MAX_RESPONSE_TOKENS, ge=16,
                            description="response budget (the authors' RL max response, paper Appendix: 2,024 tokens)")
