"""Scalar rewards, distance parsing and the reward config, on hand-computed values."""

from __future__ import annotations

import json
import math

import pytest

from compassnav.config import ConfigError, load_config
from compassnav.reward import (
    DistanceFormatError,
    RewardConfig,
    accuracy_reward,
    binary_reward,
    certainty,
    encode_ground_truth,
    gap_aware_reward,
    minmax_reward,
    parse_distances,
    softmax_score,
)
from compassnav.reward.distances import MAX_WRAPPER_DEPTH


def softmax_by_hand(ds: list[float], k: int, tau: float) -> float:
    z = [math.exp(-d / tau) for d in ds]
    return z[k] / sum(z)


def test_gap_aware_matches_equations_2_to_4_by_hand() -> None:
    ds = [2.0, 2.2, 6.0]
    # best: s0 + 1.0 * (2.2 - 2.0) / (2.0 + 1e-6)
    g = 0.2 / (2.0 + 1e-6)
    assert certainty(ds) == pytest.approx(g, rel=1e-12)
    assert gap_aware_reward(ds, 0) == pytest.approx(softmax_by_hand(ds, 0, 0.5) + g, rel=1e-12)
    assert gap_aware_reward(ds, 1) == pytest.approx(softmax_by_hand(ds, 1, 0.5), rel=1e-12)
    assert gap_aware_reward(ds, 2) == pytest.approx(softmax_by_hand(ds, 2, 0.5), rel=1e-12)
    assert gap_aware_reward(ds, 0) == pytest.approx(0.69857, abs=1e-5)


def test_parameters_change_the_reward() -> None:
    ds = [2.0, 2.2, 6.0]
    assert gap_aware_reward(ds, 1, tau=0.2) == pytest.approx(softmax_by_hand(ds, 1, 0.2))
    assert gap_aware_reward(ds, 0, beta_max=0.0) == pytest.approx(softmax_by_hand(ds, 0, 0.5))
    assert gap_aware_reward(ds, 0, beta_max=2.0) == pytest.approx(softmax_by_hand(ds, 0, 0.5) + 0.2)


def test_paper_figure4_values() -> None:
    decisive = [1.0, 2.0, 10.0]
    assert round(gap_aware_reward(decisive, 0), 2) == 1.00
    assert round(gap_aware_reward(decisive, 1), 2) == 0.12
    assert round(minmax_reward(decisive, 1), 2) == 0.89
    four = {"1": 3.0, "2": 3.0, "3": 3.0, "0": 3.0}
    for k in range(4):
        assert gap_aware_reward(four, k) == pytest.approx(0.25)
        assert minmax_reward(four, k) == 1.0
        assert binary_reward(four, k) == 1.0


def test_infeasible_and_missing_choices_score_zero() -> None:
    ds = {"0": None, "1": 2.0, "2": float("nan"), "3": float("inf"), "4": 3.0}
    for choice in (0, 2, 3, 7, None, -1):
        assert gap_aware_reward(ds, choice) == 0.0
        assert binary_reward(ds, choice) == 0.0
        assert minmax_reward(ds, choice) == 0.0
    # infeasible candidates are excluded from the softmax
    assert softmax_score(ds, 4) == pytest.approx(softmax_by_hand([2.0, 3.0], 1, 0.5))
    assert minmax_reward(ds, 1) == 1.0 and minmax_reward(ds, 4) == 0.0


def test_single_and_empty_vectors() -> None:
    assert gap_aware_reward([None, 4.2], 1) == 1.0
    assert certainty([None, 4.2]) == 1.0
    assert gap_aware_reward({}, 0) == 0.0 and certainty([]) == 0.0
    assert gap_aware_reward([None, None], 0) == 0.0


def test_certainty_edge_cases() -> None:
    assert certainty([0.0, 0.5]) == 1.0  # at the goal: eps guards the division
    assert certainty([1.0, 1.0, 5.0]) == 0.0  # a tie for the best
    assert certainty([4.0, 5.0]) == pytest.approx(0.25, rel=1e-6)
    assert certainty([1.0, 9.0]) == 1.0  # clipped


def test_minmax_linear_and_overflow_safe() -> None:
    assert minmax_reward([1.0, 3.0, 5.0], 1) == 0.5
    assert minmax_reward([-1e308, 0.0, 1e308], 1) == pytest.approx(0.5)


def test_accuracy_reward_follows_config_kind() -> None:
    ds = [1.0, 1.5, 4.0]
    assert accuracy_reward(ds, 1, RewardConfig(kind="binary")) == 0.0
    assert accuracy_reward(ds, 1, RewardConfig(kind="minmax")) == pytest.approx(2.5 / 3)
    assert accuracy_reward(ds, 1, RewardConfig(tau=0.2)) == gap_aware_reward(ds, 1, tau=0.2)


def test_parse_distances_shapes() -> None:
    vec = parse_distances('{"1": 2.1, "0": 3.4, "2": null}')
    assert vec.ids == (0, 1, 2)
    assert vec.distances[:2] == (3.4, 2.1) and math.isnan(vec.distances[2])
    assert parse_distances([3.4, 2.1]).ids == (0, 1)
    assert parse_distances({0: "1.5"}).distances == (1.5,)
    assert parse_distances({"distances": [1.0, 2.0], "answer": 0}).distances == (1.0, 2.0)
    assert parse_distances({"action_to_goal_dis": {"1": 5.0}}).ids == (1,)


def test_public_layout_moves_last_key_to_turn_around() -> None:
    vec = parse_distances({"1": 2.0, "2": 3.0, "3": 1.0}, zero_is_last_key=True)
    assert vec.ids == (0, 1, 2) and vec.distance_of(0) == 1.0
    # id 0 present: nothing is relabelled
    assert parse_distances([1.0, 2.0], zero_is_last_key=True).distance_of(1) == 2.0


@pytest.mark.parametrize(
    "bad",
    ['{"a": 1.0}', "not json", {"1": "far"}, {"1": 1.0, 1: 2.0}, {-1: 1.0}, 3.0, {"1": [1.0]}],
)
def test_parse_distances_rejects_bad_data(bad: object) -> None:
    with pytest.raises(DistanceFormatError):
        parse_distances(bad)


def _wrapped(depth: int, inner: object) -> dict:
    for _ in range(depth):
        inner = {"distances": inner}
    return inner


def test_parse_distances_bounds_wrapper_depth() -> None:
    assert parse_distances(_wrapped(MAX_WRAPPER_DEPTH, [1.0])).distances == (1.0,)
    assert parse_distances(json.dumps({"distances": json.dumps(_wrapped(2, [1.0]))})).ids == (0,)
    with pytest.raises(DistanceFormatError, match="wrapped more than"):
        parse_distances(_wrapped(MAX_WRAPPER_DEPTH + 1, [1.0]))
    deep = _wrapped(3000, [1.0])  # a Python object: no JSON parser involved
    with pytest.raises(DistanceFormatError, match="wrapped more than"):
        parse_distances(deep)


def test_ground_truth_round_trip() -> None:
    text = encode_ground_truth([3.0, None, 1.0], optimal_id=2)
    assert json.loads(text) == {"distances": {"0": 3.0, "1": None, "2": 1.0}, "answer": 2}
    assert parse_distances(text).as_list() == [3.0, None, 1.0]


def test_config_defaults_and_validation(tmp_path) -> None:
    cfg = RewardConfig()
    assert (cfg.kind, cfg.tau, cfg.beta_max, cfg.eps, cfg.w_acc, cfg.w_fmt) == (
        "gap_aware", 0.5, 1.0, 1e-6, 0.9, 0.1,
    )
    path = tmp_path / "reward.yaml"
    path.write_text("kind: minmax\ntau: 0.8\n")
    assert load_config(RewardConfig, path, ["beta_max=1.5"]).model_dump()["beta_max"] == 1.5
    for bad in (["tau=0"], ["kind=softmax"], ["taux=1"], ["w_acc=0.95"], ["beta_max=-1"]):
        with pytest.raises(ConfigError):
            load_config(RewardConfig, None, bad)
    with pytest.raises(ValueError):
        gap_aware_reward([1.0], 0, tau=0.0)
