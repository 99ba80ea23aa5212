"""A chat-completions client: one HTTP connection, the retrying :class:`Transport`, the
run's :class:`EndpointCounters` and the answer cache, behind two calls: :meth:`key` and
:meth:`post`.

What to ask and what to keep stays with the caller: the distillation teacher re-asks
malformed answers and caches only valid ones (:class:`compassnav.data.teacher.TeacherClient`);
the ``openai`` policy asks once and counts failures in a row
(:class:`compassnav.policy.openai.OpenAIGenerator`).
"""

from __future__ import annotations

import os
import time
import urllib.parse
from collections.abc import Callable
from typing import Any

from compassnav.endpoint.cache import EndpointSetupError, ResponseCache, request_key
from compassnav.endpoint.config import EndpointConfig
from compassnav.endpoint.transport import (
    DEFAULT_STEP_BUDGET_S,
    MAX_RESPONSE_BYTES,
    EndpointCounters,
    Transport,
)

URL_SCHEMES = ("http", "https")
COMPLETIONS_PATH = "/chat/completions"


def validate_endpoint(cfg: EndpointConfig, url_option: str = "url", model_option: str = "model") -> None:
    """Refuse up front what would fail every request: a URL without http(s) scheme and
    host, an empty model name (the timeout's finiteness is the config's own check).
    The options name the settings in the message (``--teacher-url`` for the CLI)."""
    url = urllib.parse.urlsplit(cfg.url)
    if url.scheme not in URL_SCHEMES or not url.hostname:
        raise EndpointSetupError(f"{url_option} {cfg.url!r} is not an http(s) URL with a host, e.g. http://host:8000/v1")
    if not cfg.model.strip():
        raise EndpointSetupError(f"{model_option} is empty: name the model the endpoint serves")


def completions_url(base: str) -> str:
    """``base`` + ``/chat/completions`` unless it names the route already."""
    base = base.rstrip("/")
    return base if base.endswith(COMPLETIONS_PATH) else base + COMPLETIONS_PATH


class ChatClient:
    """One endpoint's connection, transport, counters and cache.

    ``step_budget_s`` bounds one question (every request, retry and wait of a
    :meth:`post`); it is at least one request's timeout. httpx is imported here, when a
    client is built, never when :mod:`compassnav.endpoint` is."""

    def __init__(self, cfg: EndpointConfig, cache: ResponseCache, sleep: Callable[[float], None] = time.sleep,
                 step_budget_s: float = DEFAULT_STEP_BUDGET_S, max_bytes: int = MAX_RESPONSE_BYTES) -> None:
        import httpx  # noqa: PLC0415

        self.cfg = cfg
        self.cache = cache
        self.counters = EndpointCounters()
        self.step_budget_s = max(step_budget_s, cfg.timeout_s)
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(cfg.api_key_env)
        if key:
            headers["Authorization"] = f"Bearer {key}"
        self._client = httpx.Client(timeout=cfg.timeout_s, headers=headers)
        self.endpoint = completions_url(cfg.url)
        self.transport = Transport(self._client, self.endpoint, cfg.timeout_s, cfg.retries, cfg.backoff_s,
                                   self.counters, sleep, max_bytes)

    def key(self, body: dict[str, Any]) -> str:
        """The cache key of ``body`` at this endpoint."""
        return request_key(self.endpoint, body)

    def deadline(self) -> float:
        """A new question's deadline (``time.monotonic()`` value)."""
        return time.monotonic() + self.step_budget_s

    def post(self, body: dict[str, Any], deadline: float) -> str:
        """The assistant text; :class:`~compassnav.endpoint.transport.NoReply` when the
        retries or the budget ran out, ``EndpointRefused`` when the server refuses."""
        return self.transport.post(body, deadline)

    def close(self) -> None:
        self._client.close()
