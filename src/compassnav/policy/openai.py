"""Any OpenAI-compatible chat endpoint as a :class:`~compassnav.policy.model.Generator`.

vLLM, SGLang or a hosted API: images go as base64 JPEG ``image_url`` parts, then the text.
The transport is the distillation teacher's (:class:`compassnav.data.teacher.TeacherClient`):
bounded retries with exponential backoff on timeouts, connection errors, 429 and 5xx, a
clear error on other 4xx, and a disk cache keyed by the whole request (a rerun or a
resumed evaluation repeats no request). Unlike distillation, an unparsable answer is not
re-asked: the evaluation counts it and executes the default move, as the authors do.

Masked multiple-choice decoding uses vLLM's per-request structured outputs: the request
carries a regex that allows only ``<answer>k</answer>`` with k an offered id
(``masking="structured_outputs"``, vLLM >= 0.10; ``"guided_regex"`` for older servers;
``"none"`` for servers without it).
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from PIL import Image
from pydantic import Field

from compassnav.config import StrictModel
from compassnav.policy.answers import answer_choice_regex
from compassnav.policy.base import Prompt


class OpenAIConfig(StrictModel):
    """An OpenAI-compatible endpoint serving the navigation model (or the Stop Agent)."""

    url: str = Field("http://127.0.0.1:8000/v1", description="base URL; /chat/completions is appended")
    model: str = Field("default", description="model name sent with each request")
    api_key_env: str = Field("OPENAI_API_KEY", description="environment variable holding the key, if any")
    timeout_s: float = Field(120.0, gt=0.0, description="per-request timeout")
    retries: int = Field(3, ge=0, le=20, description="retries on timeouts, connection errors, 429 and 5xx")
    backoff_s: float = Field(1.0, ge=0.0, description="first retry delay, doubled each time")
    temperature: float = Field(0.0, ge=0.0, le=2.0, description="sampling temperature (evaluation: greedy)")
    max_tokens: int = Field(2048, ge=16, description="response budget (authors' RL max response: 2,024 tokens)")
    jpeg_quality: int = Field(95, ge=1, le=100, description="JPEG quality of the images sent")
    cache: bool = Field(True, description="reuse the answer of an identical earlier request (a rerun repeats no call); "
                        "off for sampled answers, or where an agent that stands still must be asked anew")
    max_failures_in_a_row: int = Field(
        8, ge=1, description="requests in a row that get no answer (after their retries) before the run stops with "
        "an error: an unreachable endpoint ends the run instead of filling it with default moves")
    masking: Literal["structured_outputs", "guided_regex", "none"] = Field(
        "structured_outputs", description="how the answer is restricted to the offered ids (vLLM's request fields)")


class EndpointUnavailable(ConnectionError):
    """The endpoint answered none of the last ``max_failures_in_a_row`` requests."""


def jpeg_bytes(rgb: np.ndarray, quality: int) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8)).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


class OpenAIGenerator:
    """Chat completions with images, masking, retries and a response cache."""

    def __init__(self, cfg: OpenAIConfig, cache_path: str | Path, name: str | None = None) -> None:
        from compassnav.data.config import TeacherConfig  # noqa: PLC0415
        from compassnav.data.teacher import ResponseCache, TeacherClient  # noqa: PLC0415

        self.cfg = cfg
        self.name = name or f"openai:{cfg.model}"
        transport = TeacherConfig(url=cfg.url, model=cfg.model, api_key_env=cfg.api_key_env, timeout_s=cfg.timeout_s,
                                  retries=cfg.retries, backoff_s=cfg.backoff_s, malformed_retries=0,
                                  temperature=cfg.temperature, max_tokens=cfg.max_tokens)
        self.client = TeacherClient(transport, ResponseCache(cache_path))
        self.failures_in_a_row = 0

    def body(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> dict[str, Any]:
        import base64  # noqa: PLC0415

        parts: list[dict[str, Any]] = [
            {"type": "image_url", "image_url": {
                "url": "data:image/jpeg;base64," + base64.b64encode(jpeg_bytes(img, self.cfg.jpeg_quality)).decode()}}
            for img in images
        ]
        parts.append({"type": "text", "text": prompt.user})
        body: dict[str, Any] = {
            "model": self.cfg.model,
            "messages": [{"role": "system", "content": prompt.system}, {"role": "user", "content": parts}],
            "temperature": self.cfg.temperature,
            "max_tokens": self.cfg.max_tokens,
        }
        if self.cfg.masking == "structured_outputs":
            body["structured_outputs"] = {"regex": answer_choice_regex(valid_ids)}
        elif self.cfg.masking == "guided_regex":
            body["guided_regex"] = answer_choice_regex(valid_ids)
        return body

    def generate(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> str | None:
        body = self.body(prompt, images, valid_ids)
        key = self.client.key(body)
        text = self.client.cache.get(key) if self.cfg.cache else None
        if text is not None:
            self.client.counters.cache_hits += 1
            return text
        from compassnav.data.teacher_http import TeacherUnavailable  # noqa: PLC0415

        try:  # the teacher's transport: retries, capped backoff, a deadline per request and per step
            text: str | None = self.client.transport.post(body, time.monotonic() + self.client.step_budget_s)
        except TeacherUnavailable:
            text = None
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
        from dataclasses import asdict  # noqa: PLC0415

        return asdict(self.client.counters)

    def close(self) -> None:
        self.client.close()
