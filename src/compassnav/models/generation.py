"""Local generation: a loaded checkpoint answers chat requests (a system prompt, a user
turn with images), optionally masked to ``<answer>k</answer>`` with an offered id.

The one generation function of the project: the local policy
(:class:`compassnav.policy.local.LocalGenerator`) and offline decision evaluation
(:func:`compassnav.train.evaluate.evaluate_models`) both call :func:`generate_texts`, with
the defaults of one :class:`GenerationConfig`: greedy (the paper evaluates with N = 1),
masked, and the authors' response budget
(:data:`~compassnav.prompts.answers.MAX_RESPONSE_TOKENS`). A masked request is decoded on
its own (its offered ids are its own); unmasked ones in left-padded batches. torch is
imported on the first call, never on import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import Field

from compassnav.config import StrictModel
from compassnav.prompts.answers import MAX_RESPONSE_TOKENS


class GenerationConfig(StrictModel):
    """How a local model answers (paper: greedy evaluation, N = 1; Appendix "Training
    Configurations": max response 2,024 tokens)."""

    max_new_tokens: int = Field(MAX_RESPONSE_TOKENS, ge=1,
                                description="response budget (the authors' RL max response: 2,024 tokens)")
    masked: bool = Field(True, description="restrict the answer to the offered ids (LogitsProcessor)")
    temperature: float = Field(0.0, ge=0.0, le=2.0, description="0: greedy (the paper evaluates with N = 1)")
    batch_size: int = Field(8, ge=1, description="unmasked requests decoded together (masked ones one by one)")


def chat_messages(system: str, user: str, num_images: int) -> list[dict[str, Any]]:
    """A system turn, then a user turn with ``num_images`` image slots before its text (the
    order the chat endpoint sends them in)."""
    return [
        {"role": "system", "content": [{"type": "text", "text": system}]},
        {"role": "user", "content": [*({"type": "image"} for _ in range(num_images)), {"type": "text", "text": user}]},
    ]


@dataclass(frozen=True)
class ChatRequest:
    """One question to a local model: chat-template ``messages`` with one image slot per
    entry of ``images`` (PIL images or uint8 arrays), and the ids a masked answer may name."""

    messages: list[dict[str, Any]]
    images: list[Any] = field(default_factory=list)
    valid_ids: list[int] | None = None


def _pil(image: Any):
    from PIL import Image  # noqa: PLC0415

    if isinstance(image, np.ndarray):
        return Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8))
    return image


def _sampling(cfg: GenerationConfig, pad_token_id: int | None) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"max_new_tokens": cfg.max_new_tokens, "pad_token_id": pad_token_id}
    if cfg.temperature > 0:
        kwargs.update(do_sample=True, temperature=cfg.temperature)
    else:
        kwargs.update(do_sample=False)
    return kwargs


def generate_texts(model, processor, requests: Sequence[ChatRequest], cfg: GenerationConfig | None = None) -> list[str]:
    """The model's answer to each request, in order (special tokens removed)."""
    import torch  # noqa: PLC0415
    from transformers import LogitsProcessorList  # noqa: PLC0415

    from compassnav.models.decoding import AnswerChoiceLogitsProcessor  # noqa: PLC0415

    cfg = cfg or GenerationConfig()
    tok = getattr(processor, "tokenizer", processor)
    tok.padding_side = "left"
    model.eval()
    kwargs = _sampling(cfg, tok.pad_token_id)
    texts = [processor.apply_chat_template(r.messages, tokenize=False, add_generation_prompt=True) for r in requests]
    images = [[_pil(i) for i in r.images] for r in requests]
    outs: list[Any] = []
    with torch.no_grad():
        if cfg.masked:  # valid ids differ per request: one at a time
            for r, text, imgs in zip(requests, texts, images, strict=True):
                if r.valid_ids is None:
                    raise ValueError("a masked generation needs each request's valid_ids")
                inputs = processor(text=[text], images=imgs or None, return_tensors="pt")
                procs = LogitsProcessorList([AnswerChoiceLogitsProcessor(tok, r.valid_ids)])
                g = model.generate(**inputs, logits_processor=procs, **kwargs)
                outs.append(g[0, inputs["input_ids"].shape[1]:])
        else:
            for start in range(0, len(requests), cfg.batch_size):
                chunk_text, chunk_imgs = texts[start:start + cfg.batch_size], images[start:start + cfg.batch_size]
                flat = [i for imgs in chunk_imgs for i in imgs]
                batch = processor(text=chunk_text, images=flat or None, return_tensors="pt", padding=True)
                g = model.generate(**batch, **kwargs)
                outs += list(g[:, batch["input_ids"].shape[1]:])
    return [tok.decode(o, skip_special_tokens=True) for o in outs]
