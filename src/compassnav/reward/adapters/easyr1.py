"""EasyR1 adapter (the authors' training stack): a batch reward function.

Checked against hiyouga/EasyR1 at b44b311b669bf1fd1aa2fc36f2251482ba33cb16 (2026-07-30),
``verl/workers/reward/{config,function}.py``. Point EasyR1 at it with
``worker.reward.reward_function=<compassnav>/reward/adapters/easyr1.py:compute_score``
and select the reward with ``worker.reward.reward_function_kwargs`` (YAML
``{kind: binary}``; on the command line ``worker.reward.reward_function_kwargs='{"tau":0.2}'``),
so the paper's ablation runs from the EasyR1 config alone. EasyR1 binds those kwargs
with ``functools.partial`` and calls ``compute_score(reward_inputs)``.

There is no ``worker.reward.reward_type`` key any more (EasyR1 #558, b637de8,
2025-11-16, removed it; passing it fails the config merge): EasyR1 reads the calling
convention from this module's :data:`REWARD_TYPE` (``"batch"``: one call with the
whole list). A single dict is still answered with a single dict, for older
``reward_type=sequential`` setups.

EasyR1 hands the reward only ``response``, ``response_length`` and ``ground_truth`` (the
dataset's ``answer`` column), so the distance vector travels as JSON in the ground
truth (see :func:`compassnav.reward.encode_ground_truth` and the ``easyr1`` export).
This module uses absolute imports because EasyR1 loads it from its file path.
"""

from __future__ import annotations

from typing import Any

from compassnav.reward.adapters.common import config_from_kwargs
from compassnav.reward.scoring import score_batch

REWARD_NAME = "compassnav"
"""What EasyR1 prints as the reward's name."""

REWARD_TYPE = "batch"
"""EasyR1's calling convention for this module: one call per batch of reward inputs."""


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
