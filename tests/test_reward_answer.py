"""Parsing ``<think>...</think><answer>k</answer>`` and the format / overall scores."""

from __future__ import annotations

import time

import pytest

from compassnav.reward import RewardConfig, format_reward, parse_answer, score_response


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
    ],
)
def test_malformed_cases(text: str, choice: int | None, layout: bool, integer: bool) -> None:
    p = parse_answer(text)
    assert (p.choice, p.layout_ok, p.integer_answer) == (choice, layout, integer)
    assert p.well_formed == (layout and integer)
    assert format_reward(p) == 0.5 * layout + 0.5 * integer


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
}
BASE_REPEATS = 25_000
GROWTH = 8
"""Input grows GROWTH-fold: linear parsing takes ~GROWTH x longer, quadratic GROWTH**2 x."""
LINEAR_MARGIN = 3
"""Slack over the linear ratio for timer noise; still far below quadratic (3 x 8 < 64)."""
TIMING_RUNS = 3


def _parse_seconds(text: str) -> float:
    best = float("inf")
    for _ in range(TIMING_RUNS):  # the fastest run: least disturbed by other processes
        start = time.perf_counter()
        assert parse_answer(text).choice is None
        best = min(best, time.perf_counter() - start)
    return best


@pytest.mark.parametrize("make", PATHOLOGICAL.values(), ids=PATHOLOGICAL.keys())
def test_parsing_stays_linear_on_pathological_text(make) -> None:
    """Time grows with the input's length, not its square (a regex that backtracks
    would take GROWTH**2 times longer on the GROWTH-times longer text)."""
    small = _parse_seconds(make(BASE_REPEATS))
    large = _parse_seconds(make(BASE_REPEATS * GROWTH))
    assert large < LINEAR_MARGIN * GROWTH * max(small, time.get_clock_info("perf_counter").resolution)
