"""EasyR1 adapter (the authors' training stack): a batch reward function.

Point EasyR1 at it with ``worker.reward.reward_type=batch`` and
``worker.reward.reward_function=<compassnav>/reward/adapters/easyr1.py:compute_score``;
``worker.reward.reward_function_kwargs`` (e.g. ``{kind: binary}`` or ``{tau: 0.2}``)
selects the reward, so the paper's ablation runs from the EasyR1 config alone.

EasyR1 hands the reward only ``response``, ``response_length`` and ``ground_truth``, so
the distance vector travels as JSON in the ground truth (see
:func:`compassnav.reward.encode_ground_truth`). This module uses absolute imports
because EasyR1 loads it from its file path.
"""

from __future__ import annotations

from typing import Any

from compassnav.reward.adapters.common import config_from_kwargs
from compassnav.reward.scoring import score_batch


def compute_score(
    reward_inputs: list[dict[str, Any]] | dict[str, Any], **kwargs: Any
) -> list[dict[str, float]] | dict[str, float]:
    """One ``{"overall", "accuracy", "format"}`` dict per input, in input order.

    A single dict (EasyR1's ``reward_type=sequential``) gets a single dict back.
    """
    if isinstance(reward_inputs, dict):
        return compute_score([reward_inputs], **kwargs)[0]
    if not isinstance(reward_inputs, list):
        raise TypeError("EasyR1 reward expects a list of reward inputs (or one dict)")
    cfg = config_from_kwargs(kwargs)
    responses = [item.get("response", "") for item in reward_inputs]
    truths = [item["ground_truth"] for item in reward_inputs]
    return [
        {"overall": s.overall, "accuracy": s.accuracy, "format": s.format}
        for s in score_batch(responses, truths, cfg)
    ]
