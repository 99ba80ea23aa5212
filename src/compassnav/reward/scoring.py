"""From response text to the trainer's number: accuracy, format and overall score.

``overall = w_acc * accuracy + w_fmt * format`` (0.9 / 0.1 in the authors' code), where
accuracy is the reward ``config.kind`` selects for the parsed choice. A batch goes
through the vectorised rewards, so a GRPO step's rollouts cost one numpy pass.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from compassnav.reward.answer import ParsedAnswer, format_reward, parse_answer
from compassnav.reward.batched import batch_accuracy, pad_batch
from compassnav.reward.config import RewardConfig
from compassnav.reward.distances import parse_distances
from compassnav.reward.functions import accuracy_reward


@dataclass(frozen=True)
class RewardBreakdown:
    """The scores of one response; ``overall`` is what a trainer optimises."""

    choice: int | None
    well_formed: bool
    accuracy: float
    format: float
    overall: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _breakdown(parsed: ParsedAnswer, accuracy: float, config: RewardConfig) -> RewardBreakdown:
    fmt = format_reward(parsed)
    overall = config.w_acc * accuracy + config.w_fmt * fmt
    return RewardBreakdown(parsed.choice, parsed.well_formed, accuracy, fmt, overall)


def score_response(
    response: object, distances: Any, config: RewardConfig | None = None
) -> RewardBreakdown:
    """Score one response against one distance vector."""
    cfg = config or RewardConfig()
    parsed = parse_answer(response)
    vec = parse_distances(distances, zero_is_last_key=cfg.zero_is_last_key)
    return _breakdown(parsed, accuracy_reward(vec, parsed.choice, cfg), cfg)


def score_batch(
    responses: Sequence[object], distances: Sequence[Any], config: RewardConfig | None = None
) -> list[RewardBreakdown]:
    """Score responses against their distance vectors (one vector per response)."""
    cfg = config or RewardConfig()
    if len(responses) != len(distances):
        raise ValueError(f"{len(responses)} responses but {len(distances)} distance vectors")
    parsed = [parse_answer(r) for r in responses]
    vectors = [parse_distances(d, zero_is_last_key=cfg.zero_is_last_key) for d in distances]
    batch = pad_batch(vectors, [p.choice for p in parsed])
    accuracy = batch_accuracy(batch.distances, batch.choices, cfg)
    return [_breakdown(p, float(a), cfg) for p, a in zip(parsed, accuracy, strict=True)]
