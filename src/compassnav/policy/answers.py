"""The answer a navigation model must give, as one regex: optional reasoning in
``<think>...</think>``, then ``<answer>k</answer>`` with ``k`` one of the offered ids.

Light (no torch): the ``openai`` policy sends it to vLLM as a per-request structured-output
regex, and :mod:`compassnav.policy.decoding` (the transformers ``LogitsProcessor``)
enforces the same constraint token by token.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

OPEN, CLOSE = "<answer>", "</answer>"


def valid_strings(valid_ids: Sequence[int]) -> list[str]:
    """The offered ids as the strings a model may write, ascending."""
    ids = sorted({int(i) for i in valid_ids})
    if not ids:
        raise ValueError("valid_ids is empty: there is no answer to allow")
    if ids[0] < 0:
        raise ValueError(f"candidate ids must be >= 0, got {ids[0]}")
    return [str(i) for i in ids]


def answer_choice_regex(valid_ids: Sequence[int]) -> str:
    """A regex the whole completion must match (group 1: the chosen id)."""
    ids = "|".join(re.escape(s) for s in valid_strings(valid_ids))
    return rf"(?:<think>[\s\S]*</think>\s*)?{OPEN}({ids}){CLOSE}"
