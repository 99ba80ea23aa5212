"""verl adapter: ``custom_reward_function.path=<compassnav>/reward/adapters/verl.py``,
``custom_reward_function.name=compute_score``; ``custom_reward_function.reward_kwargs``
selects the reward kind and its parameters.

The distance vector is read from ``extra_info["distances"]`` when present, else from the
ground truth (JSON or an object, as written by
:func:`compassnav.reward.encode_ground_truth`). Returns a dict whose ``score`` verl
uses as the reward; the other keys are logged. Absolute imports only: verl loads this
module from its file path.
"""

from __future__ import annotations

from typing import Any

from compassnav.reward.adapters.common import config_from_kwargs
from compassnav.reward.scoring import score_response

DISTANCES_KEY = "distances"


def compute_score(
    data_source: Any,
    solution_str: str,
    ground_truth: Any,
    extra_info: dict[str, Any] | None = None,
    **kwargs: Any,
) -> dict[str, float]:
    """Score one response: ``{"score": overall, "accuracy": ..., "format": ...}``."""
    cfg = config_from_kwargs(kwargs)
    if isinstance(extra_info, dict) and extra_info.get(DISTANCES_KEY) is not None:
        distances = extra_info[DISTANCES_KEY]
    else:
        distances = ground_truth
    s = score_response(solution_str, distances, cfg)
    return {"score": s.overall, "accuracy": s.accuracy, "format": s.format}
