"""Trainer adapters: the same reward behind TRL's, EasyR1's and verl's calling conventions.

EasyR1 and verl load a reward function from a file path (EasyR1:
``worker.reward.reward_function=path/to/file.py:compute_score``; verl:
``custom_reward_function.path`` + ``.name``), so each adapter module uses absolute imports
only and exposes a module-level ``compute_score``; :func:`adapter_path` gives that path.
"""

from __future__ import annotations

from pathlib import Path

from compassnav.reward.adapters.common import completion_text, config_from_kwargs
from compassnav.reward.adapters.trl import make_trl_reward_func


def adapter_path(framework: str) -> str:
    """``file.py:compute_score`` for EasyR1 (``easyr1``) or verl (``verl``) configs."""
    if framework not in ("easyr1", "verl"):
        raise ValueError(f"framework must be 'easyr1' or 'verl', got {framework!r}")
    return f"{Path(__file__).with_name(framework + '.py')}:compute_score"


__all__ = ["adapter_path", "completion_text", "config_from_kwargs", "make_trl_reward_func"]
