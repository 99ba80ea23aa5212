"""LoRA targets that spare the vision tower, and merging an adapter into its base (what
training adds to a loaded checkpoint; loading itself is :mod:`compassnav.models.checkpoint`,
shared with the local policy).
"""

from __future__ import annotations

import re
from pathlib import Path

from compassnav.models.checkpoint import (
    QWEN25_VL,
    ModelDirError,
    check_model_dir,
    load_model,
    load_processor,
)
from compassnav.train.config import LoraSettings, matches_vision_tower

__all__ = ["QWEN25_VL", "ModelDirError", "check_model_dir", "load_model", "load_processor", "lora_targets",
           "merge_adapter", "peft_config"]


def lora_targets(model, lora: LoraSettings) -> list[str]:
    """The module names ``lora.target_modules`` selects, refusing any in the vision tower.

    PEFT reads a string as a full-match regex over module names and a list as name
    suffixes; the same rules are applied here so the check sees what PEFT will adapt.
    """
    import torch.nn as nn

    names = [n for n, m in model.named_modules() if isinstance(m, nn.Linear)]
    spec = lora.target_modules
    if isinstance(spec, str):
        rx = re.compile(spec)
        chosen = [n for n in names if rx.fullmatch(n)]
    else:
        chosen = [n for n in names if any(n == t or n.endswith("." + t) for t in spec)]
    vision = [n for n in chosen if matches_vision_tower(n)]
    if vision:
        raise ValueError(
            f"LoRA target_modules {spec!r} matches {len(vision)} vision-tower modules (e.g. {vision[0]!r}); "
            "CompassNav adapts the language model only: use a regex on 'language_model' modules"
        )
    if not chosen:
        raise ValueError(f"LoRA target_modules {spec!r} matches no linear module of the model")
    return chosen


def peft_config(model, lora: LoraSettings):
    from peft import LoraConfig

    return LoraConfig(
        r=lora.r,
        lora_alpha=lora.alpha,
        lora_dropout=lora.dropout,
        target_modules=lora_targets(model, lora),
        task_type="CAUSAL_LM",
    )


def merge_adapter(model, processor, out: Path) -> Path:
    """Merge a PEFT adapter into its base and save a full checkpoint with the processor."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    merged = model.merge_and_unload() if hasattr(model, "merge_and_unload") else model
    merged.save_pretrained(out)
    processor.save_pretrained(out)
    return out
