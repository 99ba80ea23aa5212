"""Helpers the adapters share: reward config from framework kwargs, completion text."""

from __future__ import annotations

from typing import Any

from compassnav.reward.config import RewardConfig

FRAMEWORK_KWARGS = frozenset(
    {"trainer_state", "reward_router_address", "reward_model_tokenizer", "tokenizer"}
)
"""Keyword arguments that trainers inject on their own; they carry no reward setting."""

FORMAT_WEIGHT_ALIAS = "format_weight"
"""EasyR1's name for the format weight (its math example): w_fmt, with w_acc = 1 - w_fmt."""


def config_from_kwargs(kwargs: dict[str, Any], base: RewardConfig | None = None) -> RewardConfig:
    """A :class:`RewardConfig` from the trainer's reward kwargs (``reward_function_kwargs``
    in EasyR1, ``custom_reward_function.reward_kwargs`` in verl).

    ``config`` may hold a ready :class:`RewardConfig` or a dict; other keys are its
    fields. An unknown key raises, so a typo in a training config fails at step 0
    instead of silently running the wrong ablation.
    """
    settings = {k: v for k, v in kwargs.items() if k not in FRAMEWORK_KWARGS}
    given = settings.pop("config", None)
    if isinstance(given, RewardConfig):
        data = given.model_dump()
    elif isinstance(given, dict):
        data = dict(given)
    else:
        data = base.model_dump() if base is not None else {}
    if FORMAT_WEIGHT_ALIAS in settings:
        w_fmt = float(settings.pop(FORMAT_WEIGHT_ALIAS))
        data.update(w_fmt=w_fmt, w_acc=1.0 - w_fmt)
    data.update(settings)
    return RewardConfig.model_validate(data)


def completion_text(completion: object) -> str:
    """The assistant text of a completion: a plain string, or TRL's conversational form
    ``[{"role": "assistant", "content": str | [{"type": "text", "text": str}, ...]}]``.
    Anything unreadable becomes "" (scored as a missing answer), never an exception."""
    if isinstance(completion, str):
        return completion
    if isinstance(completion, dict):
        completion = [completion]
    if not isinstance(completion, (list, tuple)):
        return ""
    parts: list[str] = []
    for message in completion:
        if not isinstance(message, dict) or message.get("role", "assistant") != "assistant":
            continue
        content = message.get("content")
        if isinstance(content, str):
            parts.append(content)
        elif isinstance(content, (list, tuple)):
            parts.extend(
                p["text"]
                for p in content
                if isinstance(p, dict) and p.get("type", "text") == "text" and isinstance(p.get("text"), str)
            )
    return "".join(parts)
