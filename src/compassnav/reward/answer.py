"""Reading a policy's response: ``<think>...</think><answer>k</answer>``.

The policy may emit any text at all, so nothing here raises. Whitespace is tolerated
inside the tag brackets (``< answer >``), inside the blocks (``<answer> 3 </answer>``)
and around them; the authors' code strips it for the larger Qwen models. A response
is *well formed* when it is exactly one think block followed by exactly one answer
block holding a non-negative integer, with only whitespace around them.

The chosen index comes only from an answer block that stands after the reasoning: after
every think tag, the last of which closes the think block. An answer inside the think
block (the policy musing "maybe <answer>2</answer>"), inside one left open, or before it
is part of the reasoning or a guess, not the decision, and gives no choice. The think
block may be missing (the index is still read), but a response with more than one
answer block, wherever they stand, gives none: hedging with several answers must not
collect a reward.

Tags are found by :func:`scan_tags`, a single forward pass that jumps from one ``<`` to
the next and never revisits a character except the one that ends a failed tag, then
paired by a walk over the tags; run time stays linear in the text length for any input
(no backtracking blow-up on nested, repeated or unclosed tags). The scan reports how many
characters it looked at, so its linearity is tested by counting, not by timing.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

TAG_NAMES = ("think", "answer")
TAG_OPEN, TAG_CLOSE, TAG_SLASH = "<", ">", "/"
SPACE_RE = re.compile(r"\s*", re.ASCII)
"""A run of ASCII whitespace; one greedy character class, so matching it never backtracks."""
NAME_PROBE_CHARS = sum(len(name) for name in TAG_NAMES)
"""Most characters compared while trying the tag names at one position."""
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
    integer, or an answer inside or before the think block). ``think`` is the reasoning
    text of the single think block, if any. ``answer_text`` is the raw text of the single
    answer block when it stands after the reasoning, else None. ``layout_ok`` says the
    text is one think block then one answer block and nothing else; ``integer_answer``
    says that answer block (single, after the reasoning) holds only digits;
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


@dataclass(frozen=True)
class TagScan:
    """The think / answer tags of a text, in order, and the work it took to find them.

    ``chars_examined`` counts the text positions the scan reads (one tag attempt reading a
    position several times counts it once, names tried count their full length): each
    position is read once, except that a ``<`` which starts no tag costs at most
    one more for the character that ended it plus :data:`NAME_PROBE_CHARS` for the names
    tried, so ``chars_examined <= len(text) + (1 + NAME_PROBE_CHARS) * text.count("<")``.
    """

    tags: tuple[_Tag, ...]
    chars_examined: int


def _skip_space(text: str, start: int) -> int:
    return SPACE_RE.match(text, start).end()


def _tag_at(text: str, pos: int) -> tuple[_Tag | None, int, int]:
    """Read a tag at ``text[pos] == "<"``: ``<\\s*(/\\s*)?(think|answer)\\s*>``.

    Returns the tag (None if there is none), where scanning resumes, and the characters
    examined. Everything before the resume point is whitespace, ``/`` or a tag name, so
    no ``<`` is skipped; on a failure it is the character that did not fit.
    """
    i = _skip_space(text, pos + 1)
    closing = text.startswith(TAG_SLASH, i)
    if closing:
        i = _skip_space(text, i + 1)
    name = next((n for n in TAG_NAMES if text.startswith(n, i)), None)
    probed = NAME_PROBE_CHARS
    if name is not None:
        i = _skip_space(text, i + len(name))
        if text.startswith(TAG_CLOSE, i):
            end = i + 1
            return _Tag(name, closing, pos, end), end, end - pos + probed
    examined = min(i + 1, len(text)) - pos + probed
    return None, i, examined


def scan_tags(text: str) -> TagScan:
    """All think / answer tags of ``text`` in one forward pass (see :class:`TagScan`)."""
    tags: list[_Tag] = []
    examined = 0
    start = 0
    while True:
        pos = text.find(TAG_OPEN, start)
        if pos < 0:
            return TagScan(tuple(tags), examined + len(text) - start)
        examined += pos - start  # the "<" itself is the tag attempt's first position
        tag, start, cost = _tag_at(text, pos)
        examined += cost
        if tag is not None:
            tags.append(tag)


def _blocks(tags: tuple[_Tag, ...], name: str) -> list[tuple[_Tag, _Tag]] | None:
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


def _after_thinking(tags: tuple[_Tag, ...], answer_open: _Tag) -> bool:
    """The answer opens after every think tag, and the last think tag closes a block: it
    is neither inside a think block (closed or left open) nor before one."""
    last_think = next((t for t in reversed(tags) if t.name == "think"), None)
    return last_think is None or (last_think.closing and last_think.end <= answer_open.start)


def parse_answer(text: object) -> ParsedAnswer:
    """Parse a response; never raises (non-strings are treated as empty responses).

    The choice is read only from the single answer block, and only when it stands after
    the reasoning (:func:`_after_thinking`); an answer inside or before the think block
    gives no choice and no format credit for its digits.
    """
    if not isinstance(text, str):
        return ParsedAnswer(None, None, None, layout_ok=False, integer_answer=False)
    tags = scan_tags(text).tags
    answers = _blocks(tags, "answer")
    thinks = _blocks(tags, "think")
    answer_text = None
    choice = None
    integer_answer = False
    if answers is not None and len(answers) == 1 and _after_thinking(tags, answers[0][0]):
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
