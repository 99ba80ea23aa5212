"""TRL adapter: a reward function for ``GRPOTrainer(reward_funcs=...)``.

TRL calls ``reward_func(prompts=..., completions=..., completion_ids=..., **columns)``
where ``columns`` are the dataset's other columns as lists of batch length; the
function returns one float per completion and needs a ``__name__`` (TRL logs the
reward under it). The distance vector comes from a dataset column (default
``distances``) whose values may be dicts, lists or JSON strings.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

from compassnav.reward.adapters.common import completion_text
from compassnav.reward.config import RewardConfig
from compassnav.reward.scoring import score_batch

Component = Literal["overall", "accuracy", "format"]


def make_trl_reward_func(
    config: RewardConfig | None = None,
    *,
    distances_column: str = "distances",
    component: Component = "overall",
) -> Callable[..., list[float]]:
    """Build a TRL reward function for ``config`` (default: the paper's gap-aware reward).

    ``component`` picks what it returns: the overall score (default), or only the
    accuracy or format part, for trainers that weight several reward functions
    themselves (``GRPOConfig.reward_weights``).
    """
    cfg = config or RewardConfig()
    if component not in ("overall", "accuracy", "format"):
        raise ValueError(f"component must be overall, accuracy or format, got {component!r}")

    def reward_func(
        prompts: Any = None, completions: Any = None, completion_ids: Any = None, **columns: Any
    ) -> list[float]:
        texts = [completion_text(c) for c in (completions or [])]
        if distances_column not in columns:
            raise KeyError(
                f"dataset column {distances_column!r} is missing; the reward got "
                f"columns {sorted(k for k in columns if k != 'trainer_state')}"
            )
        distances = list(columns[distances_column])
        return [getattr(s, component) for s in score_batch(texts, distances, cfg)]

    reward_func.__name__ = f"compassnav_{cfg.kind}_{component}"
    reward_func.__qualname__ = reward_func.__name__
    return reward_func
