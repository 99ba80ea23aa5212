"""The chat endpoint: any OpenAI-compatible ``/chat/completions`` server (vLLM, SGLang,
a hosted API) as used by the distillation teacher and by the ``openai`` policy.

One concept per module: :mod:`.config` (the shared settings), :mod:`.body` (the request:
images as data URLs, the answer mask), :mod:`.transport` (one POST with a deadline and a
size limit, retried with a capped backoff), :mod:`.cache` (answers on disk, keyed by
URL and request), :mod:`.client` (all of it behind one object). Below ``data/`` and
``policy/``; imports only :mod:`compassnav.prompts` and :mod:`compassnav.config`, and
httpx only when a client is built.
"""

from compassnav.endpoint.body import Masking, chat_body, image_url
from compassnav.endpoint.cache import EndpointSetupError, ResponseCache, request_key
from compassnav.endpoint.client import ChatClient, completions_url, validate_endpoint
from compassnav.endpoint.config import EndpointConfig
from compassnav.endpoint.transport import (
    DEFAULT_STEP_BUDGET_S,
    MAX_BACKOFF_S,
    MAX_RESPONSE_BYTES,
    EndpointCounters,
    EndpointRefused,
    NoReply,
    Transport,
    retry_after_s,
)

__all__ = [
    "DEFAULT_STEP_BUDGET_S",
    "MAX_BACKOFF_S",
    "MAX_RESPONSE_BYTES",
    "ChatClient",
    "EndpointConfig",
    "EndpointCounters",
    "EndpointRefused",
    "EndpointSetupError",
    "Masking",
    "NoReply",
    "ResponseCache",
    "Transport",
    "chat_body",
    "completions_url",
    "image_url",
    "request_key",
    "retry_after_s",
    "validate_endpoint",
]
