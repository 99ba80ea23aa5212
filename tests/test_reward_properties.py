"""Property tests: no input crashes a reward, every reward lies in [0, 1], rewards respect
the distance order, and the batched forms equal the scalar ones."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compassnav.reward import (
    NO_CHOICE,
    RewardConfig,
    batch_binary,
    batch_certainty,
    batch_gap_aware,
    batch_minmax,
    binary_reward,
    certainty,
    format_reward,
    gap_aware_reward,
    minmax_reward,
    pad_batch,
    parse_answer,
    score_batch,
    score_response,
)
from compassnav.reward.answer import NAME_PROBE_CHARS, scan_tags

FAST = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

any_distance = st.one_of(
    st.none(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-5.0, max_value=50.0),
    st.sampled_from([0.0, 1.0, 1.0, 2.5, -1.0, 1e-300, 1e308]),
)
distance_lists = st.lists(any_distance, max_size=12)
distance_dicts = st.dictionaries(
    st.one_of(st.integers(0, 20), st.integers(0, 20).map(str)), any_distance, max_size=12
).filter(lambda d: len({int(k) for k in d}) == len(d))
any_distances = st.one_of(distance_lists, distance_dicts)
choices = st.one_of(st.none(), st.integers(-3, 25))
params = st.fixed_dictionaries(
    {
        "tau": st.floats(1e-3, 10.0),
        "beta_max": st.floats(0.0, 3.0),
        "eps": st.floats(1e-12, 1.0),
    }
)

TAGS = ["<think>", "</think>", "<answer>", "</answer>", "< answer >", "</ think>"]
fragments = st.one_of(st.sampled_from(TAGS), st.text(max_size=20), st.integers(-5, 99).map(str))
responses = st.one_of(
    st.text(),
    st.lists(fragments, max_size=30).map("".join),
    st.integers(1, 5).map(lambda k: "<answer>" * k + "1" + "</answer>" * k),
    st.just("<think>" + "x" * 100_000 + "</think><answer>1</answer>"),
)


def in_unit(x: float) -> bool:
    return math.isfinite(x) and 0.0 <= x <= 1.0


@FAST
@given(any_distances, choices, params)
def test_every_reward_is_finite_and_in_unit_range(distances, choice, p) -> None:
    assert in_unit(gap_aware_reward(distances, choice, **p))
    assert in_unit(binary_reward(distances, choice))
    assert in_unit(minmax_reward(distances, choice))
    assert in_unit(certainty(distances, eps=p["eps"]))


@FAST
@given(responses, any_distances, st.sampled_from(["gap_aware", "binary", "minmax"]))
def test_any_text_scores_in_unit_range(text, distances, kind) -> None:
    parsed = parse_answer(text)
    assert in_unit(format_reward(parsed))
    cfg = RewardConfig(kind=kind)
    s = score_response(text, distances, cfg)
    assert in_unit(s.overall) and in_unit(s.accuracy) and in_unit(s.format)
    (b,) = score_batch([text], [distances], cfg)
    assert b.overall == pytest.approx(s.overall, abs=1e-12)


REFERENCE_TAG_RE = re.compile(r"<\s*(/\s*)?(think|answer)\s*>", re.ASCII)
"""The tag grammar as one regex: what the hand-written, counted scanner must agree with."""
TAG_PIECES = ["<", ">", "/", " ", "\t", "\n", "think", "answer", "thin", "answe", "x", "٣"]


@FAST
@given(st.one_of(responses, st.lists(st.sampled_from(TAG_PIECES), max_size=40).map("".join)))
def test_tag_scanner_matches_the_tag_grammar(text) -> None:
    scan = scan_tags(text)
    expected = [(m.group(2), m.group(1) is not None, m.start(), m.end())
                for m in REFERENCE_TAG_RE.finditer(text)]
    assert [(t.name, t.closing, t.start, t.end) for t in scan.tags] == expected
    assert len(text) <= scan.chars_examined <= len(text) + (1 + NAME_PROBE_CHARS) * text.count("<")


@FAST
@given(responses)
def test_a_choice_only_comes_from_an_answer_after_thinking(text) -> None:
    parsed = parse_answer(text)
    if parsed.choice is not None:
        tags = scan_tags(text).tags
        (answer_open,) = [t for t in tags if t.name == "answer" and not t.closing]
        thinks = [t for t in tags if t.name == "think"]
        assert all(t.end <= answer_open.start for t in thinks)
        assert not thinks or thinks[-1].closing


feasible_lists = st.lists(st.floats(-100.0, 1000.0), min_size=1, max_size=10)


@FAST
@given(feasible_lists, params)
def test_closer_never_scores_lower_and_argmin_scores_highest(ds, p) -> None:
    rewards = {
        "gap_aware": [gap_aware_reward(ds, k, **p) for k in range(len(ds))],
        "minmax": [minmax_reward(ds, k) for k in range(len(ds))],
        "binary": [binary_reward(ds, k) for k in range(len(ds))],
    }
    best = min(range(len(ds)), key=ds.__getitem__)
    for name, r in rewards.items():
        assert r[best] == max(r), name
        if name == "binary":
            continue
        for i in range(len(ds)):
            for j in range(len(ds)):
                if ds[i] < ds[j]:
                    assert r[i] >= r[j], (name, ds, i, j)


def random_cases(n: int, width: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Distances with infeasible entries, ties, negatives and huge values; choices with
    no-answer and out-of-range columns."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.0, 12.0, size=(n, width))
    d = np.where(rng.random((n, width)) < 0.15, np.round(d), d)  # ties
    special = rng.choice(
        np.array([np.nan, np.inf, -np.inf, -2.0, 0.0, 1e308, -1e308]), size=(n, width)
    )
    d = np.where(rng.random((n, width)) < 0.15, special, d)
    c = rng.integers(-1, width + 2, size=n)
    return d, c


def test_batched_equals_scalar_on_10000_random_cases() -> None:
    d, c = random_cases(10_000, 8, seed=7)
    cfgs = [dict(tau=0.5, beta_max=1.0, eps=1e-6), dict(tau=0.2, beta_max=1.5, eps=1e-3)]
    for p in cfgs:
        batched = batch_gap_aware(d, c, **p)
        scalar = [gap_aware_reward(list(row), int(k), **p) for row, k in zip(d, c, strict=True)]
        np.testing.assert_allclose(batched, scalar, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(batch_binary(d, c), [binary_reward(list(r), int(k)) for r, k in zip(d, c, strict=True)])
    np.testing.assert_allclose(
        batch_minmax(d, c), [minmax_reward(list(r), int(k)) for r, k in zip(d, c, strict=True)],
        rtol=0, atol=1e-12,
    )
    np.testing.assert_allclose(batch_certainty(d), [certainty(list(r)) for r in d], rtol=0, atol=1e-12)


def test_mask_equals_marking_infeasible() -> None:
    d, c = random_cases(2_000, 6, seed=3)
    mask = np.random.default_rng(4).random(d.shape) < 0.8
    masked = np.where(mask, d, np.nan)
    np.testing.assert_array_equal(batch_gap_aware(d, c, mask), batch_gap_aware(masked, c))
    np.testing.assert_array_equal(batch_minmax(d, c, mask), batch_minmax(masked, c))
    np.testing.assert_array_equal(batch_binary(d, c, mask), batch_binary(masked, c))


@FAST
@given(st.lists(st.tuples(distance_dicts, choices), max_size=8), params)
def test_pad_batch_with_sparse_ids_equals_scalar(rows, p) -> None:
    vectors = [r[0] for r in rows]
    picks = [r[1] for r in rows]
    batch = pad_batch(vectors, picks)
    got = batch_gap_aware(batch.distances, batch.choices, **p)
    want = [gap_aware_reward(v, k, **p) for v, k in rows]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert all(col == NO_CHOICE or col >= 0 for col in batch.choices)


def test_empty_and_degenerate_batches() -> None:
    assert batch_gap_aware(np.zeros((3, 0)), [0, 1, -1]).tolist() == [0.0, 0.0, 0.0]
    assert batch_minmax(np.zeros((0, 4)), []).shape == (0,)
    assert batch_gap_aware([[np.nan, 2.0]], [1]).tolist() == [1.0]
    with pytest.raises(ValueError):
        batch_gap_aware([1.0, 2.0], [0])
