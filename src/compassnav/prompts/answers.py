"""The answer every navigation prompt asks for, and its length: optional reasoning in
``<think>...</think>``, then ``<answer>k</answer>`` with ``k`` one of the offered ids.

Light (no torch, no HTTP): the chat endpoint (:mod:`compassnav.endpoint`) sends the regex
to vLLM as a per-request structured-output constraint, and the local model layer
(:mod:`compassnav.models.decoding`, a transformers ``LogitsProcessor``) enforces the same
constraint token by token. Reading an answer is :func:`compassnav.reward.answer.parse_answer`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

OPEN, CLOSE = "<answer>", "</answer>"

STOP_ANSWER, CONTINUE_ANSWER = 1, 0
"""The Stop Agent's answers, as its Appendix prompt asks: "Output ONLY 1 if the robot should
STOP. Output ONLY 0 if the robot should CONTINUE" (``<answer>1</answer>`` / ``<answer>0</answer>``).
The Stop Agent parses them, stop samples are labelled with them, SFT trains them."""

MAX_RESPONSE_TOKENS = 2024
"""The response budget of a navigation answer, in tokens: the authors' EasyR1 RFT config
(paper, Appendix "Training Configurations": max prompt 7,000 / max response 2,024 tokens).
The one source of the number: RFT's completion length, the EasyR1 export, the local and
the ``openai`` policy and the distillation teacher all default to it, so a model is never
asked to answer in more tokens than it was trained to produce (nor SFT targets longer
than RFT could reproduce)."""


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
