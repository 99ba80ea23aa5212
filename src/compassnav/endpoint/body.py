"""The chat-completions request body: system prompt, then the user turn with its images
(base64 data URLs, in order) and the text, the sampling settings and, where the server
supports it, the answer mask.

Built here once for the teacher and the ``openai`` policy: the body is also the cache key
(:func:`compassnav.endpoint.cache.request_key`), so two builders drifting apart would
silently split one cache into two.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from typing import Any, Literal

from compassnav.prompts.answers import answer_choice_regex

Masking = Literal["structured_outputs", "guided_regex", "none"]
"""How the answer is restricted to the offered ids: vLLM's per-request structured outputs
(vLLM >= 0.10), its older ``guided_regex`` field, or not at all (servers without either)."""

JPEG_MAGIC = b"\xff\xd8\xff"


def image_url(image: bytes) -> str:
    """An encoded image (JPEG or PNG bytes, told apart by the magic number) as a data URL."""
    mime = "image/jpeg" if image[:3] == JPEG_MAGIC else "image/png"
    return f"data:{mime};base64,{base64.b64encode(image).decode()}"


def chat_body(model: str, system: str, user: str, images: Sequence[bytes], *, temperature: float, max_tokens: int,
              valid_ids: Sequence[int] | None = None, masking: Masking = "none", seed: int | None = None) -> dict[str, Any]:
    """The request for one question. ``seed`` (a re-ask after a malformed answer) makes the
    request, and so its cache key, differ from the first ask's; ``masking`` other than
    ``none`` needs ``valid_ids``."""
    parts: list[dict[str, Any]] = [{"type": "image_url", "image_url": {"url": image_url(img)}} for img in images]
    parts.append({"type": "text", "text": user})
    body: dict[str, Any] = {
        "model": model,
        "messages": [{"role": "system", "content": system}, {"role": "user", "content": parts}],
        "temperature": temperature,
        "max_tokens": max_tokens,
    }
    if masking != "none":
        if valid_ids is None:
            raise ValueError(f"masking {masking!r} needs the offered ids")
        regex = answer_choice_regex(valid_ids)
        if masking == "structured_outputs":
            body["structured_outputs"] = {"regex": regex}
        else:
            body["guided_regex"] = regex
    if seed:
        body["seed"] = seed
    return body
