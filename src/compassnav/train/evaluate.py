"""Offline decision evaluation: a checkpoint answers every decision point of an RFT set.

Per model: top-1 agreement with the oracle (the answer is a nearest candidate), the mean
overall reward (0.9 x accuracy + 0.1 x format, the training reward), and the invalid
rate (no readable answer, or an id that is not a candidate). Greedy decoding by default
(the paper evaluates with N = 1), masked to the valid ids and within the authors' response
budget unless told otherwise: the defaults are those of
:class:`compassnav.models.generation.GenerationConfig`, the same as the local policy's,
and generation is the same function (:func:`compassnav.models.generation.generate_texts`).

Every evaluation names the set it scored (:func:`scored_set`: split(s), scenes, decisions)
and, for each model that records its training data, the scenes the two share: a score on
a model's own training scenes is flagged, never passed off as held-out.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from compassnav.models.generation import ChatRequest, GenerationConfig, generate_texts
from compassnav.reward.config import RewardConfig
from compassnav.reward.scoring import score_batch
from compassnav.train.datasets import rft_rows
from compassnav.train.heldout import DataIdentity, data_identity, shared_scenes

HELD_OUT, SEEN, UNKNOWN = "held-out", "training scenes", "unknown"
"""What a scored set is to the models scored on it: no scene of any model's training data
(held-out), some (training scenes), or no model records its training data (unknown)."""


def generate_answers(model, processor, rows: list[dict[str, Any]], generation: GenerationConfig | None = None) -> list[str]:
    """Each row's answer from the one local generation function (masked to the row's
    candidate ids when ``generation.masked``)."""
    from compassnav.train.datasets import pil_image

    requests = [ChatRequest(r["prompt"], [pil_image(r["images"][0])], list(range(r["num_candidates"]))) for r in rows]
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


@dataclass(frozen=True)
class ScoredSet:
    """The decisions an evaluation scored and what they are to each model."""

    data: DataIdentity
    kind: str
    """:data:`HELD_OUT`, :data:`SEEN` or :data:`UNKNOWN`."""
    shared_scenes: dict[str, list[str] | None]
    """Per model: the scored scenes it was trained on (None: it records no training data)."""

    def describe(self) -> str:
        """``"held-out: 40 decisions from 4 val scenes"``."""
        return f"{self.kind}: {self.data.describe()}"

    def warnings(self) -> list[str]:
        return [f"{name} was trained on {len(s)} of the {len(self.data.scene_ids)} scored scenes "
                f"({', '.join(s[:3])}{', ...' if len(s) > 3 else ''}): its score is not held-out"
                for name, s in self.shared_scenes.items() if s]

    def to_json(self) -> dict[str, Any]:
        return {"set": self.kind, "description": self.describe(), **asdict(self.data),
                "shared_scenes": self.shared_scenes, "warnings": self.warnings()}


def scored_set(models: dict[str, Path], data: Path, max_samples: int | None = None) -> ScoredSet:
    """What ``data`` (its first ``max_samples``) is to each model of ``models``."""
    ident = data_identity(Path(data), max_samples)
    shared = {name: shared_scenes(ident, Path(path)) for name, path in models.items()}
    known = [s for s in shared.values() if s is not None]
    kind = UNKNOWN if not known else SEEN if any(known) else HELD_OUT
    return ScoredSet(ident, kind, shared)
