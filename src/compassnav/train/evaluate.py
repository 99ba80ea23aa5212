"""Offline decision evaluation: a checkpoint answers every decision point of an RFT set.

Per model: top-1 agreement with the oracle (the answer is a nearest candidate), the mean
overall reward (0.9 x accuracy + 0.1 x format, the training reward), and the invalid
rate (no readable answer, or an id that is not a candidate). Greedy decoding by default
(the paper evaluates with N = 1), masked to the valid ids and within the authors' response
budget unless told otherwise: the defaults are those of
:class:`compassnav.models.generation.GenerationConfig`, the same as the local policy's,
and generation is the same function (:func:`compassnav.models.generation.generate_texts`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from compassnav.models.generation import ChatRequest, GenerationConfig, generate_texts
from compassnav.reward.config import RewardConfig
from compassnav.reward.scoring import score_batch
from compassnav.train.datasets import rft_rows


def generate_answers(model, processor, rows: list[dict[str, Any]], generation: GenerationConfig | None = None) -> list[str]:
    """Each row's answer from the one local generation function (masked to the row's
    candidate ids when ``generation.masked``)."""
    from compassnav.train.datasets import _pil

    requests = [ChatRequest(r["prompt"], [_pil(r["images"][0])], list(range(r["num_candidates"]))) for r in rows]
    return generate_texts(model, processor, requests, generation)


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
                    generation: GenerationConfig | None = None, max_pixels: int | None = None,
                    reward: RewardConfig | None = None, cpu_threads: int | None = 1) -> dict[str, dict[str, float]]:
    """``{name: metrics}`` for each checkpoint directory, side by side on the same samples."""
    from compassnav.models.checkpoint import load_model
    from compassnav.train.runs import use_cpu_threads

    use_cpu_threads(cpu_threads)
    rows = rft_rows(Path(data), max_samples)
    results = {}
    for name, path in models.items():
        model, processor = load_model(Path(path), max_pixels)
        texts = generate_answers(model, processor, rows, generation)
        results[name] = decision_metrics(texts, rows, reward)
    return results
