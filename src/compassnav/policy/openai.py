"""Any OpenAI-compatible chat endpoint as a :class:`~compassnav.policy.model.Generator`.

vLLM, SGLang or a hosted API: images go as base64 JPEG ``image_url`` parts, then the text.
Everything about the endpoint is the endpoint layer's (:mod:`compassnav.endpoint`, shared
with the distillation teacher): the request body, bounded retries with a capped
exponential backoff on timeouts, connection errors, 429 and 5xx, a clear error on other
4xx, and a disk cache keyed by the whole request (a rerun or a resumed evaluation repeats
no request). Unlike distillation, an unparsable answer is not re-asked: the evaluation
counts it and executes the default move, as the authors do.

Masked multiple-choice decoding uses vLLM's per-request structured outputs: the request
carries a regex that allows only ``<answer>k</answer>`` with k an offered id
(``masking="structured_outputs"``, vLLM >= 0.10; ``"guided_regex"`` for older servers;
``"none"`` for servers without it).
"""

from __future__ import annotations

import io
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from pydantic import Field

from compassnav.endpoint import (
    ChatClient,
    EndpointConfig,
    EndpointRefused,
    Masking,
    NoReply,
    ResponseCache,
    chat_body,
    validate_endpoint,
)
from compassnav.policy.base import Prompt


class OpenAIConfig(EndpointConfig):
    """An OpenAI-compatible endpoint serving the navigation model (or the Stop Agent)."""

    jpeg_quality: int = Field(95, ge=1, le=100, description="JPEG quality of the images sent")
    cache: bool = Field(True, description="reuse the answer of an identical earlier request (a rerun repeats no call); "
                        "off for sampled answers, or where an agent that stands still must be asked anew")
    max_failures_in_a_row: int = Field(
        8, ge=1, description="requests in a row that get no answer (after their retries) before the run stops with "
        "an error: an unreachable endpoint ends the run instead of filling it with default moves")
    masking: Masking = Field(
        "structured_outputs", description="how the answer is restricted to the offered ids (vLLM's request fields)")


class EndpointUnavailable(ConnectionError):
    """The endpoint answered none of the last ``max_failures_in_a_row`` requests, or refused
    one outright (``refused``: HTTP 401 / 404 / 400, a wrong key, URL or model name, which no
    retry mends). ``role`` says whose endpoint it is (the navigation policy or the Stop
    Agent: one model may serve both). Both are attributes, kept when the exception travels
    from a worker process (BaseException pickles its ``__dict__``)."""

    role = "policy"
    refused = False

    def describe(self) -> str:
        """What a user is told (no endpoint address: a server's client must not learn it)."""
        who = "the policy's" if self.role == "policy" else "the Stop Agent's"
        if self.refused:
            return f"{who} model endpoint refused the request (check its URL, model name and key)"
        return f"{who} model endpoint gives no answer; retry later"


def jpeg_bytes(rgb: np.ndarray, quality: int) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8)).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


class OpenAIGenerator:
    """Chat completions with images, masking, retries and a response cache."""

    def __init__(self, cfg: OpenAIConfig, cache_path: str | Path, name: str | None = None) -> None:
        validate_endpoint(cfg, "openai.url", "openai.model")
        self.cfg = cfg
        self.name = name or f"openai:{cfg.model}"
        self.client = ChatClient(cfg, ResponseCache(cache_path, option="the openai cache"))
        self.failures_in_a_row = 0

    def body(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> dict[str, Any]:
        return chat_body(self.cfg.model, prompt.system, prompt.user,
                         [jpeg_bytes(img, self.cfg.jpeg_quality) for img in images],
                         temperature=self.cfg.temperature, max_tokens=self.cfg.max_tokens,
                         valid_ids=valid_ids, masking=self.cfg.masking)

    def generate(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> str | None:
        body = self.body(prompt, images, valid_ids)
        key = self.client.key(body)
        text = self.client.cache.get(key) if self.cfg.cache else None
        if text is not None:
            self.client.counters.cache_hits += 1
            return text
        try:  # the endpoint's transport: retries, capped backoff, a deadline per request and per step
            text = self.client.post(body, self.client.deadline())
        except NoReply:
            text = None
        except EndpointRefused as exc:  # 4xx: a wrong key, URL or model name; no retry mends it
            refused = EndpointUnavailable(f"{self.client.endpoint} refused the request: {exc}; check the URL, "
                                          "the model name and the key")
            refused.refused = True
            raise refused from None
        if text is None:
            self.failures_in_a_row += 1
            if self.failures_in_a_row >= self.cfg.max_failures_in_a_row:
                raise EndpointUnavailable(f"{self.client.endpoint} gave no answer to {self.failures_in_a_row} requests "
                                          f"in a row ({self.stats()}); is the server up?")
            return None
        self.failures_in_a_row = 0
        if self.cfg.cache:
            self.client.cache.put(key, text)
        return text

    def stats(self) -> dict[str, int]:
        return asdict(self.client.counters)

    def close(self) -> None:
        self.client.close()
