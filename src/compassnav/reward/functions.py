"""The scalar rewards of paper §4.2: gap-aware hybrid (eqs. 2-4) and its two baselines.

Each function scores one chosen candidate against one distance vector, in plain Python
(``math``), so one call costs microseconds and the batched numpy forms in
:mod:`compassnav.reward.batched` have an independent implementation to be tested
against. All return a finite float in [0, 1] for any input: a missing (``None``),
unknown or infeasible choice scores 0, and so does a vector with no feasible candidate.
Ties for the nearest candidate all count as the argmin.
"""

from __future__ import annotations

import math
from typing import Any

from compassnav.reward.config import (
    DEFAULT_BETA_MAX,
    DEFAULT_EPS,
    DEFAULT_TAU,
    RewardConfig,
)
from compassnav.reward.distances import DistanceVector, parse_distances

SINGLE_CANDIDATE_CERTAINTY = 1.0
"""Certainty with exactly one feasible candidate: there is nothing to confuse it with."""


def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x


def check_params(tau: float, beta_max: float, eps: float) -> None:
    if not (tau > 0.0 and math.isfinite(tau)):
        raise ValueError(f"tau must be a positive finite number, got {tau}")
    if not (beta_max >= 0.0 and math.isfinite(beta_max)):
        raise ValueError(f"beta_max must be a non-negative finite number, got {beta_max}")
    if not (eps > 0.0 and math.isfinite(eps)):
        raise ValueError(f"eps must be a positive finite number, got {eps}")


def _vector(distances: Any) -> DistanceVector:
    return distances if isinstance(distances, DistanceVector) else parse_distances(distances)


def _gap(d1: float, d2: float, eps: float) -> float:
    """Eq. 3: clip((d2 - d1) / (|d1| + eps), 0, 1). Overflow to inf clips to 1."""
    return _clip01((d2 - d1) / (abs(d1) + eps))


def certainty(distances: Any, *, eps: float = DEFAULT_EPS) -> float:
    """Decision certainty g_t (eq. 3): the normalised gap between the best two options.

    0 with no feasible candidate or a tie for the best; 1 with a single feasible one.
    """
    check_params(DEFAULT_TAU, DEFAULT_BETA_MAX, eps)
    feasible = sorted(_vector(distances).feasible())
    if not feasible:
        return 0.0
    if len(feasible) == 1:
        return SINGLE_CANDIDATE_CERTAINTY
    return _gap(feasible[0], feasible[1], eps)


def softmax_score(distances: Any, choice: int | None, *, tau: float = DEFAULT_TAU) -> float:
    """Base score s_t of eq. 2: softmax(-d / tau) over the feasible candidates.

    Shifted by the minimum distance, so the largest term is exp(0) = 1 and nothing
    overflows; far candidates underflow to 0, their limit.
    """
    check_params(tau, DEFAULT_BETA_MAX, DEFAULT_EPS)
    vec = _vector(distances)
    d_choice = vec.distance_of(choice)
    feasible = vec.feasible()
    if not math.isfinite(d_choice) or not feasible:
        return 0.0
    m = min(feasible)
    total = math.fsum(math.exp(-(d - m) / tau) for d in feasible)
    return math.exp(-(d_choice - m) / tau) / total


def gap_aware_reward(
    distances: Any,
    choice: int | None,
    *,
    tau: float = DEFAULT_TAU,
    beta_max: float = DEFAULT_BETA_MAX,
    eps: float = DEFAULT_EPS,
) -> float:
    """Gap-aware hybrid reward (eq. 4): s[choice] + beta_max * g * [choice is the argmin].

    Decisive when one candidate is clearly best (large g: the argmin gets the bonus and
    saturates at 1), nuanced when several are nearly as good (small g: the softmax
    alone spreads the reward). Clipped to [0, 1].
    """
    check_params(tau, beta_max, eps)
    vec = _vector(distances)
    d_choice = vec.distance_of(choice)
    if not math.isfinite(d_choice):
        return 0.0
    s = softmax_score(vec, choice, tau=tau)
    is_best = d_choice == min(vec.feasible())
    bonus = beta_max * certainty(vec, eps=eps) if is_best else 0.0
    return _clip01(s + bonus)


def binary_reward(distances: Any, choice: int | None) -> float:
    """Sparse baseline: 1 for the nearest candidate (any of them on a tie), else 0."""
    vec = _vector(distances)
    d_choice = vec.distance_of(choice)
    if not math.isfinite(d_choice):
        return 0.0
    return 1.0 if d_choice == min(vec.feasible()) else 0.0


def minmax_reward(distances: Any, choice: int | None) -> float:
    """Linear baseline: (d_max - d) / (d_max - d_min) over the feasible candidates.

    1.0 when all feasible distances are equal: the paper's "misleadingly perfect" score
    for a random guess among indistinguishable options (Figure 4C).
    """
    vec = _vector(distances)
    d_choice = vec.distance_of(choice)
    if not math.isfinite(d_choice):
        return 0.0
    feasible = vec.feasible()
    d_min, d_max = min(feasible), max(feasible)
    if d_max == d_min:
        return 1.0
    span = d_max - d_min
    if math.isfinite(span):
        return _clip01((d_max - d_choice) / span)
    # the span overflowed: halving is exact for such large numbers and cannot overflow
    return _clip01((d_max / 2 - d_choice / 2) / (d_max / 2 - d_min / 2))


def accuracy_reward(distances: Any, choice: int | None, config: RewardConfig) -> float:
    """The accuracy reward that ``config.kind`` selects (the paper's reward ablation)."""
    if config.kind == "gap_aware":
        return gap_aware_reward(
            distances, choice, tau=config.tau, beta_max=config.beta_max, eps=config.eps
        )
    if config.kind == "binary":
        return binary_reward(distances, choice)
    return minmax_reward(distances, choice)
