"""Reading a policy's response: ``<think>...</think><answer>k</answer>``.

The policy may emit any text at all, so nothing here raises. Whitespace is tolerated
inside the tag brackets (``< answer >``), inside the blocks (``<answer> 3 </answer>``)
and around them; the authors' code strips it for the larger Qwen models. A response
is *well formed* when it is exactly one think block followed by exactly one answer
block holding a non-negative integer, with only whitespace around them.

The chosen index is read from the answer block even when the think block is missing,
but never from a response with more than one answer block: hedging with several
answers must not collect a reward.

Tags are found with one linear regex scan and paired by a token walk, so run time
stays linear in the text length for any input (no backtracking blow-up on nested or
unclosed tags).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

TAG_RE = re.compile(r"<\s*(/\s*)?(think|answer)\s*>", re.ASCII)
INTEGER_RE = re.compile(r"[0-9]+", re.ASCII)
MAX_ID_DIGITS = 9
"""Longer digit strings are no candidate id; also keeps int() far from its size limit."""

FORMAT_STRUCTURE_CREDIT = 0.5
FORMAT_INTEGER_CREDIT = 0.5
"""Format reward as in the authors' code: 0.5 for the full think-then-answer layout
plus 0.5 for an all-digit answer."""


@dataclass(frozen=True)
class ParsedAnswer:
    """What a response says.

    ``choice`` is the chosen candidate id or None (missing, several answers, not an
    integer). ``think`` is the reasoning text of the single think block, if any.
    ``layout_ok`` says the text is one think block then one answer block and nothing
    else; ``integer_answer`` says the single answer block holds only digits;
    ``well_formed`` is both.
    """

    choice: int | None
    think: str | None
    answer_text: str | None
    layout_ok: bool
    integer_answer: bool

    @property
    def well_formed(self) -> bool:
        return self.layout_ok and self.integer_answer


@dataclass(frozen=True)
class _Tag:
    name: str
    closing: bool
    start: int
    end: int


def _tags(text: str) -> list[_Tag]:
    return [
        _Tag(m.group(2), m.group(1) is not None, m.start(), m.end())
        for m in TAG_RE.finditer(text)
    ]


def _blocks(tags: list[_Tag], name: str) -> list[tuple[_Tag, _Tag]] | None:
    """The ``name`` blocks as (open, close) pairs; None if that tag is unbalanced or
    nested (an open tag not directly followed by its close among ``name`` tags)."""
    own = [t for t in tags if t.name == name]
    if len(own) % 2:
        return None
    pairs = []
    for opening, closing in zip(own[0::2], own[1::2], strict=True):
        if opening.closing or not closing.closing:
            return None
        pairs.append((opening, closing))
    return pairs


def parse_answer(text: object) -> ParsedAnswer:
    """Parse a response; never raises (non-strings are treated as empty responses)."""
    if not isinstance(text, str):
        return ParsedAnswer(None, None, None, layout_ok=False, integer_answer=False)
    tags = _tags(text)
    answers = _blocks(tags, "answer")
    thinks = _blocks(tags, "think")
    answer_text = None
    choice = None
    integer_answer = False
    if answers is not None and len(answers) == 1:
        opening, closing = answers[0]
        answer_text = text[opening.end : closing.start]
        stripped = answer_text.strip()
        integer_answer = INTEGER_RE.fullmatch(stripped) is not None
        if integer_answer and len(stripped.lstrip("0")) <= MAX_ID_DIGITS:
            choice = int(stripped)
    think = None
    if thinks is not None and len(thinks) == 1:
        think = text[thinks[0][0].end : thinks[0][1].start].strip()
    layout_ok = (
        len(tags) == 4
        and [(t.name, t.closing) for t in tags]
        == [("think", False), ("think", True), ("answer", False), ("answer", True)]
        and not text[: tags[0].start].strip()
        and not text[tags[1].end : tags[2].start].strip()
        and not text[tags[3].end :].strip()
    )
    return ParsedAnswer(choice, think, answer_text, layout_ok, integer_answer)


def format_reward(parsed: ParsedAnswer) -> float:
    """0.5 for the full think-then-answer layout + 0.5 for an all-digit single answer."""
    structure = FORMAT_STRUCTURE_CREDIT if parsed.layout_ok else 0.0
    integer = FORMAT_INTEGER_CREDIT if parsed.integer_answer else 0.0
    return structure + integer
