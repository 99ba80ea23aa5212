"""Offline decision evaluation: a checkpoint answers every decision point of an RFT set.

Per model: top-1 agreement with the oracle (the answer is a nearest candidate), the mean
overall reward (0.9 x accuracy + 0.1 x format, the training reward), and the invalid
rate (no readable answer, or an id that is not a candidate). Greedy decoding by default
(the paper evaluates with N = 1); ``masked`` constrains the answer to valid ids with
:class:`compassnav.policy.decoding.AnswerChoiceLogitsProcessor`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from compassnav.reward.config import RewardConfig
from compassnav.reward.scoring import score_batch
from compassnav.train.datasets import rft_rows


def generate_answers(model, processor, rows: list[dict[str, Any]], *, max_new_tokens: int = 32,
                     batch_size: int = 8, masked: bool = False, temperature: float = 0.0) -> list[str]:
    import torch
    from transformers import LogitsProcessorList

    from compassnav.policy.decoding import AnswerChoiceLogitsProcessor
    from compassnav.train.datasets import _pil

    tok = processor.tokenizer
    tok.padding_side = "left"
    model.eval()
    texts: list[str] = []
    for start in range(0, len(rows), batch_size):
        chunk = rows[start:start + batch_size]
        prompts = [processor.apply_chat_template(r["prompt"], tokenize=False, add_generation_prompt=True) for r in chunk]
        images = [_pil(r["images"][0]) for r in chunk]
        batch = processor(text=prompts, images=images, return_tensors="pt", padding=True)
        kwargs: dict[str, Any] = dict(max_new_tokens=max_new_tokens, pad_token_id=tok.pad_token_id)
        kwargs.update(do_sample=True, temperature=temperature) if temperature > 0 else kwargs.update(do_sample=False)
        outs = []
        with torch.no_grad():
            if masked:  # valid ids differ per sample: one row at a time
                for i, r in enumerate(chunk):
                    one = {k: v[i:i + 1] for k, v in batch.items() if k in ("input_ids", "attention_mask", "mm_token_type_ids")}
                    one.update(pixel_values=processor(text=[prompts[i]], images=[images[i]], return_tensors="pt")["pixel_values"],
                               image_grid_thw=batch["image_grid_thw"][i:i + 1])
                    proc = AnswerChoiceLogitsProcessor(tok, list(range(r["num_candidates"])))
                    g = model.generate(**one, logits_processor=LogitsProcessorList([proc]), **kwargs)
                    outs.append(g[0, one["input_ids"].shape[1]:])
            else:
                g = model.generate(**batch, **kwargs)
                outs = list(g[:, batch["input_ids"].shape[1]:])
        texts += [tok.decode(o, skip_special_tokens=True) for o in outs]
    return texts


def decision_metrics(texts: list[str], rows: list[dict[str, Any]], reward: RewardConfig | None = None) -> dict[str, float]:
    scores = score_batch(texts, [r["distances"] for r in rows], reward or RewardConfig())
    agree = invalid = 0
    for s, r in zip(scores, rows, strict=True):
        d = r["distances"]
        ok = s.choice is not None and 0 <= s.choice < len(d) and d[s.choice] is not None
        if not ok:
            invalid += 1
            continue
        best = min(x for x in d if x is not None and math.isfinite(x))
        agree += d[s.choice] == best
    n = len(rows)
    return {
        "samples": n,
        "top1_agreement": agree / n,
        "mean_reward": sum(s.overall for s in scores) / n,
        "mean_accuracy_reward": sum(s.accuracy for s in scores) / n,
        "invalid_rate": invalid / n,
        "format_rate": sum(s.format > 0 for s in scores) / n,
    }


def evaluate_models(models: dict[str, Path], data: Path, *, max_samples: int | None = None,
                    max_new_tokens: int = 32, masked: bool = False, max_pixels: int | None = None,
                    reward: RewardConfig | None = None, cpu_threads: int | None = 1) -> dict[str, dict[str, float]]:
    """``{name: metrics}`` for each checkpoint directory, side by side on the same samples."""
    from compassnav.train.models import load_model
    from compassnav.train.runs import use_cpu_threads

    use_cpu_threads(cpu_threads)
    rows = rft_rows(Path(data), max_samples)
    results = {}
    for name, path in models.items():
        model, processor = load_model(Path(path), max_pixels)
        texts = generate_answers(model, processor, rows, max_new_tokens=max_new_tokens, masked=masked)
        results[name] = decision_metrics(texts, rows, reward)
    return results
