"""Probes of what a checkpoint's answer depends on, read from its answer-digit logits.

Greedy decoding hides how sure a model is and why; these read the distribution of the
token right after ``<answer>`` directly (teacher forcing the prompt and ``<answer>``):

- :func:`answer_probabilities`: ``P(digit k | image, prompt)`` for each candidate id;
- :func:`answer_token_loss`: the cross-entropy of the correct id's digit, i.e. the loss
  on the answer token alone (SFT's loss also covers the fixed ``<answer>`` tags);
- :func:`image_sensitivity`: how far those probabilities move when the image is
  replaced by a black one of the same size. A navigator that ignores its view moves
  them by ~0; one that reads it moves them by a large fraction of 1.

Single-digit ids only (every candidate id below 10), which covers the control task and
the usual navigation views. Rows are :func:`compassnav.train.datasets.rft_rows` rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from compassnav.prompts.answers import OPEN


@dataclass(frozen=True)
class ImageSensitivity:
    """Answer probabilities with the real image against a black one, over ``samples``."""

    samples: int
    max_abs_change: float
    mean_abs_change: float  # mean over samples of the largest change among the ids
    argmax_changed: float  # share of samples whose most likely id changes


def _digit_ids(tokenizer, n: int) -> list[int]:
    if n > 10:
        raise ValueError(f"probes read one digit; {n} candidates need two")
    ids = []
    for k in range(n):
        enc = tokenizer.encode(str(k), add_special_tokens=False)
        if len(enc) != 1:
            raise ValueError(f"the tokenizer spells {k!r} with {len(enc)} tokens; expected 1")
        ids.append(enc[0])
    return ids


def answer_probabilities(model, processor, rows: list[dict[str, Any]], *, black: bool = False):
    """``(len(rows), n)`` tensor: softmax over the full vocabulary at the answer position,
    read at each candidate id's digit (rows may sum to less than 1). ``black`` replaces
    each image by a black one of its size. One row per forward pass, so no padding can
    shift the multimodal positions."""
    import torch
    from PIL import Image

    from compassnav.train.datasets import pil_image

    tok = processor.tokenizer
    model.eval()
    out = []
    with torch.no_grad():
        for r in rows:
            digits = _digit_ids(tok, r["num_candidates"])
            text = processor.apply_chat_template(r["prompt"], tokenize=False, add_generation_prompt=True) + OPEN
            img = pil_image(r["images"][0])
            if black:
                img = Image.new("RGB", img.size)
            batch = processor(text=[text], images=[img], return_tensors="pt")
            logits = model(**batch).logits[0, -1]
            out.append(torch.softmax(logits.float(), dim=-1)[digits])
    return out


def answer_token_loss(model, processor, rows: list[dict[str, Any]]) -> float:
    """Mean ``-log P(optimal id's digit)`` at the answer position."""
    import math

    probs = answer_probabilities(model, processor, rows)
    return sum(-math.log(max(float(p[r["optimal_id"]]), 1e-30)) for p, r in zip(probs, rows, strict=True)) / len(rows)


def answer_accuracy(model, processor, rows: list[dict[str, Any]]) -> float:
    """Share of rows whose most likely id (among the candidates) is the optimal one."""
    probs = answer_probabilities(model, processor, rows)
    return sum(int(p.argmax()) == r["optimal_id"] for p, r in zip(probs, rows, strict=True)) / len(rows)


def image_sensitivity(model, processor, rows: list[dict[str, Any]]) -> ImageSensitivity:
    real = answer_probabilities(model, processor, rows)
    dark = answer_probabilities(model, processor, rows, black=True)
    changes = [float((a - b).abs().max()) for a, b in zip(real, dark, strict=True)]
    flips = [int(a.argmax()) != int(b.argmax()) for a, b in zip(real, dark, strict=True)]
    return ImageSensitivity(len(rows), max(changes), sum(changes) / len(changes), sum(flips) / len(flips))
