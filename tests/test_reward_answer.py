"""Parsing ``<think>...</think><answer>k</answer>`` and the format / overall scores."""

from __future__ import annotations

import pytest

from compassnav.reward import RewardConfig, format_reward, parse_answer, score_response
from compassnav.reward import answer as answer_module


@pytest.mark.parametrize(
    "text",
    [
        "<think>go left</think><answer>3</answer>",
        "  <think>\n go left \n</think>\n\n<answer> 3 </answer>\n",
        "< think >go left</ think ><  answer >3</answer >",
    ],
)
def test_well_formed_with_whitespace(text: str) -> None:
    p = parse_answer(text)
    assert (p.choice, p.think, p.well_formed) == (3, "go left", True)
    assert format_reward(p) == 1.0


@pytest.mark.parametrize(
    ("text", "choice", "layout", "integer"),
    [
        ("<answer>2</answer>", 2, False, True),  # no think: choice read, layout broken
        ("<think>a</think><answer>2</answer><answer>3</answer>", None, False, False),
        ("<think>a <answer>1</answer></think><answer>2</answer>", None, False, False),
        ("<think>a</think><answer>two</answer>", None, True, False),
        ("<think>a</think><answer>-1</answer>", None, True, False),
        ("<think>a</think><answer>2.0</answer>", None, True, False),
        ("<think>a</think>", None, False, False),
        ("<think>a</think><answer>2", None, False, False),
        ("<answer><answer>1</answer></answer>", None, False, False),
        ("I pick 2", None, False, False),
        ("", None, False, False),
        ("prefix <think>a</think><answer>1</answer>", 1, False, True),
        ("<think>a</think><answer>1</answer> trailing", 1, False, True),
        ("<think>a</think><answer>007</answer>", 7, True, True),
        ("<think>a</think><answer>" + "9" * 40 + "</answer>", None, True, True),
        ("<think>a</think><answer>٣</answer>", None, True, False),  # non-ASCII digit
        # the choice comes only from an answer after the think block
        ("<think>maybe <answer>2</answer></think>", None, False, False),
        ("<think>maybe < answer > 2 </answer ></ think >", None, False, False),
        ("<answer>2</answer><think>a</think>", None, False, False),
        ("<answer>2</answer>\n<think>a</think>\n", None, False, False),
        ("<think>maybe <answer>2</answer>", None, False, False),  # think left open
        ("<think>a</think><answer>2</answer><think>b</think>", None, False, False),
        ("<answer>2</answer></think>", None, False, False),  # inside a think opened earlier
        ("</think><answer>2</answer>", 2, False, True),  # think opened in the prompt
        ("<think>a</think></think><answer>2</answer>", 2, False, True),
    ],
)
def test_malformed_cases(text: str, choice: int | None, layout: bool, integer: bool) -> None:
    p = parse_answer(text)
    assert (p.choice, p.layout_ok, p.integer_answer) == (choice, layout, integer)
    assert p.well_formed == (layout and integer)
    assert format_reward(p) == 0.5 * layout + 0.5 * integer


@pytest.mark.parametrize(
    "text", ["<think>maybe <answer>2</answer></think>", "<answer>2</answer><think>x</think>"]
)
def test_answer_not_after_thinking_scores_nothing(text: str) -> None:
    ds = {"0": 5.0, "1": 3.0, "2": 1.0}
    assert score_response("<think>x</think><answer>2</answer>", ds).overall > 0.9
    scored = score_response(text, ds)
    assert (scored.accuracy, scored.format, scored.overall) == (0.0, 0.0, 0.0)
    assert parse_answer(text).answer_text is None


def test_non_string_input_is_an_empty_answer() -> None:
    p = parse_answer(None)
    assert p.choice is None and format_reward(p) == 0.0


def test_overall_is_weighted_sum() -> None:
    ds = {"0": 5.0, "1": 2.1, "2": 3.4}
    full = score_response("<think>x</think><answer>2</answer>", ds)
    assert full.format == 1.0
    assert full.overall == pytest.approx(0.9 * full.accuracy + 0.1)
    no_think = score_response("<answer>1</answer>", ds, RewardConfig(w_acc=0.5, w_fmt=0.5))
    assert no_think.accuracy == 1.0 and no_think.format == 0.5
    assert no_think.overall == pytest.approx(0.75)
    assert score_response("no answer", ds).overall == 0.0


PATHOLOGICAL = {
    "repeated open tags": lambda n: "<answer>" * n,
    "unbalanced think/answer": lambda n: "<think>" * n + "</answer>" * n,
    "one long unclosed tag": lambda n: "<" + " " * (10 * n),
    "many unclosed tags": lambda n: "< / " * n,
    "bare brackets": lambda n: "<" * n,
    "tag names cut short": lambda n: "<thin<answe< /think" * n,
    "answers nested in think": lambda n: "<think>" + "<answer>1</answer>" * n + "</think>",
}
BASE_REPEATS = 1_000
GROWTH = 8
"""Input grows GROWTH-fold: a linear scan reads ~GROWTH x more, a quadratic one GROWTH**2 x."""


def _positions_read(text: str, monkeypatch: pytest.MonkeyPatch) -> int:
    """Text positions read while ``parse_answer`` scans ``text`` (counted, not timed)."""
    scans: list[answer_module.TagScan] = []
    real_scan = answer_module.scan_tags

    def counting_scan(t: str) -> answer_module.TagScan:
        scans.append(real_scan(t))
        return scans[-1]

    with monkeypatch.context() as patch:
        patch.setattr(answer_module, "scan_tags", counting_scan)
        assert parse_answer(text).choice is None
    assert len(scans) == 1, "parse_answer scans the text exactly once"
    return scans[0].chars_examined


@pytest.mark.parametrize("make", PATHOLOGICAL.values(), ids=PATHOLOGICAL.keys())
def test_parsing_stays_linear_on_pathological_text(make, monkeypatch) -> None:
    """The work grows with the input's length, not its square: every position is read
    once, plus a constant per ``<`` (the documented bound of ``TagScan``), and a
    GROWTH-times longer text costs GROWTH times the work (a backtracking scan would
    cost GROWTH**2 times)."""
    per_bracket = 1 + answer_module.NAME_PROBE_CHARS
    work = {}
    for n in (BASE_REPEATS, BASE_REPEATS * GROWTH):
        text = make(n)
        work[n] = _positions_read(text, monkeypatch)
        assert len(text) <= work[n] <= len(text) + per_bracket * text.count("<")
    small, large = work[BASE_REPEATS], work[BASE_REPEATS * GROWTH]
    assert large <= GROWTH * small + per_bracket  # one constant-size head or tail at most
