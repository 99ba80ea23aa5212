"""Loading a Qwen2.5-VL checkpoint: what training, offline evaluation and the local policy
all start from.

:func:`load_model` takes any local Qwen2.5-VL directory (the paper's
``Qwen2.5-VL-7B-Instruct``, a merged SFT model, the tiny model) and returns the model and
an image-only processor (:class:`compassnav.models.processor.ImageOnlyQwenVLProcessor`),
built explicitly: ``AutoProcessor`` silently returns a bare tokenizer when the video
processor cannot load, so trainers always get ``processing_class=`` this processor.
torch and transformers are imported when a checkpoint is loaded, never on import.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

QWEN25_VL = "qwen2_5_vl"


class ModelDirError(ValueError):
    """A directory is not a usable Qwen2.5-VL checkpoint."""


def check_model_dir(model_dir: Path) -> dict[str, Any]:
    """The checkpoint's ``config.json``, or :class:`ModelDirError` saying what is wrong."""
    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise ModelDirError(f"model directory {str(model_dir)!r} does not exist")
    cfg_path = model_dir / "config.json"
    if not cfg_path.is_file():
        raise ModelDirError(f"{str(model_dir)!r} is not a model checkpoint: it has no config.json")
    try:
        cfg = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as exc:
        raise ModelDirError(f"{str(cfg_path)!r} is not valid JSON: {exc}") from exc
    if cfg.get("model_type") != QWEN25_VL:
        raise ModelDirError(
            f"{str(model_dir)!r} is a {cfg.get('model_type')!r} checkpoint, not a Qwen2.5-VL one "
            f"(model_type {QWEN25_VL!r}); CompassNav trains Qwen2.5-VL models"
        )
    if not any(model_dir.glob("*.safetensors")) and not any(model_dir.glob("*.bin")):
        raise ModelDirError(f"{str(model_dir)!r} has a config but no weights (*.safetensors)")
    if not (model_dir / "tokenizer.json").is_file() and not (model_dir / "tokenizer_config.json").is_file():
        raise ModelDirError(f"{str(model_dir)!r} has no tokenizer (tokenizer.json)")
    return cfg


def load_processor(model_dir: Path, max_pixels: int | None = None):
    from transformers import AutoTokenizer
    from transformers.models.qwen2_vl.image_processing_pil_qwen2_vl import Qwen2VLImageProcessorPil

    from compassnav.models.processor import ImageOnlyQwenVLProcessor

    model_dir = Path(model_dir)
    tokenizer = AutoTokenizer.from_pretrained(model_dir)
    image_processor = Qwen2VLImageProcessorPil.from_pretrained(model_dir)
    if max_pixels is not None:
        set_max_pixels(image_processor, max_pixels)
    template = None
    for name in ("chat_template.jinja", "chat_template.json"):
        path = model_dir / name
        if path.is_file():
            text = path.read_text()
            template = json.loads(text)["chat_template"] if name.endswith(".json") else text
            break
    template = template or getattr(tokenizer, "chat_template", None)
    if not template:
        raise ModelDirError(f"{str(model_dir)!r} has no chat template")
    return ImageOnlyQwenVLProcessor(image_processor, tokenizer, chat_template=template)


def set_max_pixels(image_processor, max_pixels: int) -> None:
    """Cap the image resolution (the real model sees 1920x1080 frames; CPUs cannot)."""
    image_processor.max_pixels = max_pixels
    min_pixels = min(getattr(image_processor, "min_pixels", None) or max_pixels, max_pixels)
    image_processor.min_pixels = min_pixels
    if isinstance(getattr(image_processor, "size", None), dict):
        image_processor.size = {"shortest_edge": min_pixels, "longest_edge": max_pixels}


def load_model(model_dir: Path, max_pixels: int | None = None, dtype: str | None = None):
    """``(model, processor)`` for a local Qwen2.5-VL checkpoint directory."""
    import torch
    from transformers import Qwen2_5_VLForConditionalGeneration

    check_model_dir(model_dir)
    kwargs: dict[str, Any] = {}
    if dtype is not None:
        kwargs["dtype"] = getattr(torch, dtype)
    model = Qwen2_5_VLForConditionalGeneration.from_pretrained(Path(model_dir), **kwargs)
    processor = load_processor(model_dir, max_pixels)
    model.generation_config.pad_token_id = processor.tokenizer.pad_token_id
    return model, processor
