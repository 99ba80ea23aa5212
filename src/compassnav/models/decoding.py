"""Masked multiple-choice decoding: once the model opens ``<answer>``, only a valid
candidate id followed by ``</answer>`` can be sampled.

Two forms of the same constraint:

- :class:`AnswerChoiceLogitsProcessor` for ``transformers`` ``generate`` (and TRL's
  ``generation_kwargs``): free text until the decoded tail ends with ``<answer>``, then a
  small state machine over the id's digits (Qwen tokenizers split digits one per token,
  so ``12`` is two steps: ``1`` may continue, ``12`` may close) and the tokens of
  ``</answer>``, then free again.
- :func:`answer_choice_regex` for vLLM structured outputs
  (``SamplingParams(structured_outputs=StructuredOutputsParams(regex=...))``), which
  match the whole completion.

The answer grammar itself (tags, ids, regex) is :mod:`compassnav.prompts.answers`, shared
with the chat endpoint's request mask. Imports ``torch`` and ``transformers``: import
this module only where they are installed.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from transformers import LogitsProcessor

from compassnav.prompts.answers import CLOSE, OPEN, answer_choice_regex, valid_strings

_TAIL_TOKENS = 24  # generated tokens decoded per step: enough for "<answer>" + id + close


class AnswerChoiceLogitsProcessor(LogitsProcessor):
    """Allow only ``valid_ids`` inside ``<answer>...</answer>``.

    The state of each row is read from its decoded generated tail (the prompt, which may
    quote ``<answer>`` in its instructions, is never looked at): after ``<answer>`` and
    the digits ``D`` so far, the next token may be a digit ``d`` when ``D + d`` begins a
    valid id, or the first token of ``</answer>`` when ``D`` is a valid id; inside the
    closing tag only its next token is allowed. Anything else leaves the row free.
    """

    def __init__(self, tokenizer, valid_ids: Sequence[int]) -> None:
        self.tokenizer = tokenizer
        self.valid = set(valid_strings(valid_ids))
        self.prefixes = {v[:k] for v in self.valid for k in range(len(v) + 1)}
        self.digit_token: dict[str, int] = {}
        for d in "0123456789":
            ids = tokenizer.encode(d, add_special_tokens=False)
            if len(ids) != 1:
                raise ValueError(f"the tokenizer spells digit {d!r} with {len(ids)} tokens; expected 1")
            self.digit_token[d] = ids[0]
        self.close_ids: list[int] = tokenizer.encode(CLOSE, add_special_tokens=False)
        self.close_texts = [tokenizer.decode(self.close_ids[:k]) for k in range(len(self.close_ids))]
        self._prompt_len: int | None = None
        self._last_len = -1

    def _allowed(self, tail: str) -> list[int] | None:
        """Token ids allowed after the generated text ``tail``; None = unconstrained."""
        at = tail.rfind(OPEN)
        if at < 0:
            return None
        rest = tail[at + len(OPEN):]
        digits = rest[: len(rest) - len(rest.lstrip("0123456789"))]
        after = rest[len(digits):]
        if digits not in self.prefixes:
            return None
        if after == "":
            allowed = [self.digit_token[d] for d in "0123456789" if digits + d in self.prefixes]
            if digits in self.valid:
                allowed.append(self.close_ids[0])
            return allowed or None
        if digits in self.valid and after in self.close_texts:
            return [self.close_ids[self.close_texts.index(after)]]
        return None

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        length = input_ids.shape[1]
        if self._prompt_len is None or length != self._last_len + 1:
            self._prompt_len = length  # a new generate call: everything so far is prompt
        self._last_len = length
        start = max(self._prompt_len, length - _TAIL_TOKENS)
        if start >= length:
            return scores
        for row in range(input_ids.shape[0]):
            tail = self.tokenizer.decode(input_ids[row, start:].tolist(), skip_special_tokens=False)
            allowed = self._allowed(tail)
            if allowed is None:
                continue
            keep = scores[row, allowed].clone()
            scores[row, :] = -float("inf")
            scores[row, allowed] = keep
        return scores


__all__ = ["AnswerChoiceLogitsProcessor", "answer_choice_regex"]
