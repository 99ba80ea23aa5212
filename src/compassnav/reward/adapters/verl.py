"""verl adapter: ``custom_reward_function.path=<compassnav>/reward/adapters/verl.py``,
``custom_reward_function.name=compute_score``; ``custom_reward_function.reward_kwargs``
selects the reward kind and its parameters.

Checked against volcengine/verl at b178a3cd56f58b2d502255daba591e92833930a7
(2026-01-29): ``verl/trainer/ppo/reward.py`` (``get_custom_reward_fn`` merges
``reward_kwargs`` into every call), ``verl/workers/reward_manager/naive.py`` and the
reward loop's ``naive.py`` (keyword call ``compute_score(data_source=, solution_str=,
ground_truth=, extra_info=)``, plus ``reward_router_address`` / ``reward_model_tokenizer``
under the reward loop, which :func:`config_from_kwargs` ignores). ``reward_kwargs`` is not
in verl's ``ppo_trainer.yaml``, so Hydra needs the ``+`` to add it on the command line:
``+custom_reward_function.reward_kwargs.kind=binary``,
``+custom_reward_function.reward_kwargs.tau=0.2``.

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
