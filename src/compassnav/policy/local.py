"""A transformers checkpoint directory as a :class:`~compassnav.policy.model.Generator`.

The model and its processor come from ``compassnav.train.models.load_model`` (the tiny
offline Qwen2.5-VL in tests, any saved Qwen2.5-VL checkpoint otherwise); decoding is
greedy and masked by ``compassnav.policy.decoding.AnswerChoiceLogitsProcessor``, which
allows only the offered ids after ``<answer>``. Everything heavy is imported when the
first checkpoint is loaded, never when :mod:`compassnav.policy` is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from compassnav.config import StrictModel
from compassnav.policy.base import Prompt


class LocalConfig(StrictModel):
    path: str = Field("", description="checkpoint directory (model + processor, saved with save_pretrained); "
                      "filled in from the spec local:DIR")
    max_new_tokens: int = Field(2048, ge=1, description="response budget (authors' RL max response: 2,024 tokens)")
    masked: bool = Field(True, description="restrict the answer to the offered ids (LogitsProcessor)")


class LocalGenerator:
    def __init__(self, cfg: LocalConfig) -> None:
        from compassnav.train.models import load_model  # noqa: PLC0415

        if not Path(cfg.path).is_dir():
            raise ValueError(f"local policy: {cfg.path} is not a checkpoint directory")
        self.cfg = cfg
        self.name = f"local:{Path(cfg.path).name}"
        self.model, self.processor = load_model(Path(cfg.path))
        self.model.eval()
        self.calls = 0

    def generate(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> str | None:
        import torch  # noqa: PLC0415
        from PIL import Image  # noqa: PLC0415

        from compassnav.policy.decoding import AnswerChoiceLogitsProcessor  # noqa: PLC0415

        pil = [Image.fromarray(np.ascontiguousarray(i, dtype=np.uint8)) for i in images]
        messages = [
            {"role": "system", "content": [{"type": "text", "text": prompt.system}]},
            {"role": "user", "content": [*({"type": "image"} for _ in pil), {"type": "text", "text": prompt.user}]},
        ]
        text = self.processor.apply_chat_template(messages, tokenize=False, add_generation_prompt=True)
        inputs = self.processor(text=[text], images=pil or None, return_tensors="pt")
        tokenizer = getattr(self.processor, "tokenizer", self.processor)
        processors = [AnswerChoiceLogitsProcessor(tokenizer, valid_ids)] if self.cfg.masked else []
        with torch.no_grad():
            out = self.model.generate(**inputs, max_new_tokens=self.cfg.max_new_tokens, do_sample=False,
                                      logits_processor=processors)
        self.calls += 1
        return tokenizer.decode(out[0, inputs["input_ids"].shape[1]:], skip_special_tokens=True)

    def stats(self) -> dict[str, int]:
        return {"requests": self.calls}

    def close(self) -> None:
        pass
