"""A transformers checkpoint directory as a :class:`~compassnav.policy.model.Generator`.

The model and its processor come from the model layer
(:func:`compassnav.models.checkpoint.load_model`: the tiny offline Qwen2.5-VL in tests,
any saved Qwen2.5-VL checkpoint otherwise) and answers from its one generation function
(:func:`compassnav.models.generation.generate_texts`, the same offline evaluation uses):
greedy, masked to the offered ids after ``<answer>``, within the authors' response budget.
Everything heavy is imported when the first checkpoint is loaded, never when
:mod:`compassnav.policy` is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from compassnav.models.generation import (
    ChatRequest,
    GenerationConfig,
    chat_messages,
    generate_texts,
)
from compassnav.policy.base import Prompt


class LocalConfig(GenerationConfig):
    """A local checkpoint and how it answers (the generation defaults are the model layer's)."""

    path: str = Field("", description="checkpoint directory (model + processor, saved with save_pretrained); "
                      "filled in from the spec local:DIR")


class LocalGenerator:
    def __init__(self, cfg: LocalConfig) -> None:
        from compassnav.models.checkpoint import load_model  # noqa: PLC0415

        if not Path(cfg.path).is_dir():
            raise ValueError(f"local policy: {cfg.path} is not a checkpoint directory")
        self.cfg = cfg
        self.name = f"local:{Path(cfg.path).name}"
        self.model, self.processor = load_model(Path(cfg.path))
        self.model.eval()
        self.calls = 0

    def generate(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> str | None:
        request = ChatRequest(chat_messages(prompt.system, prompt.user, len(images)), list(images), list(valid_ids))
        [text] = generate_texts(self.model, self.processor, [request], self.cfg)
        self.calls += 1
        return text

    def stats(self) -> dict[str, int]:
        return {"requests": self.calls}

    def close(self) -> None:
        pass
