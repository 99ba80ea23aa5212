"""Vectorised rewards over a padded batch: the form a trainer uses for a whole rollout.

Inputs are a ``(B, N)`` float array of distances (NaN / inf / masked-out entries are
infeasible or padding) and a ``(B,)`` integer array of chosen *columns* (-1, or any
out-of-range column, for "no valid answer"). Every function returns a ``(B,)`` float64
array equal, up to float rounding, to the scalar form in
:mod:`compassnav.reward.functions` applied row by row; that equality is tested on
10,000 random cases. :func:`pad_batch` builds these arrays from ragged distance
vectors with arbitrary candidate ids.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from compassnav.reward.config import DEFAULT_BETA_MAX, DEFAULT_EPS, DEFAULT_TAU, RewardConfig
from compassnav.reward.distances import parse_distances
from compassnav.reward.functions import SINGLE_CANDIDATE_CERTAINTY, check_params

NO_CHOICE = -1
"""Column index meaning "the response chose nothing usable"."""


@dataclass(frozen=True)
class PaddedBatch:
    """Ragged distance vectors padded to one array.

    ``distances[b, k]`` is the distance of candidate ``ids[b, k]`` (NaN when
    infeasible or padding, where ``ids`` is -1); ``choices[b]`` is the column of the
    chosen candidate or :data:`NO_CHOICE`.
    """

    distances: np.ndarray
    ids: np.ndarray
    choices: np.ndarray


def pad_batch(vectors: Sequence[Any], choices: Sequence[int | None]) -> PaddedBatch:
    """Pad distance vectors (any shape :func:`parse_distances` reads) and map choices
    from candidate ids to columns."""
    if len(vectors) != len(choices):
        raise ValueError(f"{len(vectors)} distance vectors but {len(choices)} choices")
    parsed = [parse_distances(v) for v in vectors]
    width = max((len(p.ids) for p in parsed), default=0)
    dist = np.full((len(parsed), width), np.nan)
    ids = np.full((len(parsed), width), NO_CHOICE, dtype=np.int64)
    cols = np.full(len(parsed), NO_CHOICE, dtype=np.int64)
    for b, (vec, choice) in enumerate(zip(parsed, choices, strict=True)):
        n = len(vec.ids)
        dist[b, :n] = vec.distances
        ids[b, :n] = vec.ids
        if choice is not None and choice in vec.ids:
            cols[b] = vec.ids.index(choice)
    return PaddedBatch(dist, ids, cols)


@dataclass(frozen=True)
class _Prepared:
    """Per-row quantities shared by the three rewards."""

    dd: np.ndarray  # distances with infeasible entries set to +inf
    d_choice: np.ndarray  # distance of the chosen column (+inf if none)
    valid: np.ndarray  # the choice is an in-range, feasible column
    count: np.ndarray  # number of feasible candidates
    d1: np.ndarray  # best distance (+inf if none)
    d2: np.ndarray  # second-best distance (+inf if fewer than two)
    rows: np.ndarray
    cols: np.ndarray


def _prepare(distances: Any, choices: Any, mask: Any) -> _Prepared:
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"distances must be a (batch, candidates) array, got shape {d.shape}")
    b, n = d.shape
    c = np.asarray(choices, dtype=np.int64).reshape(-1)
    if c.shape[0] != b:
        raise ValueError(f"{b} rows of distances but {c.shape[0]} choices")
    feasible = np.isfinite(d)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != d.shape:
            raise ValueError(f"mask shape {m.shape} differs from distances shape {d.shape}")
        feasible &= m
    rows = np.arange(b)
    if n == 0:
        inf = np.full(b, np.inf)
        return _Prepared(d, inf, np.zeros(b, bool), np.zeros(b, np.int64), inf, inf, rows, c)
    in_range = (c >= 0) & (c < n)
    cols = np.where(in_range, c, 0)
    dd = np.where(feasible, d, np.inf)
    valid = in_range & feasible[rows, cols]
    best_col = dd.argmin(axis=1)
    d1 = dd[rows, best_col]
    if n >= 2:
        rest = dd.copy()
        rest[rows, best_col] = np.inf
        d2 = rest.min(axis=1)
    else:
        d2 = np.full(b, np.inf)
    d_choice = np.where(valid, dd[rows, cols], np.inf)
    return _Prepared(dd, d_choice, valid, feasible.sum(axis=1), d1, d2, rows, cols)


def _certainty(p: _Prepared, eps: float) -> np.ndarray:
    with np.errstate(all="ignore"):
        gap = np.clip((p.d2 - p.d1) / (np.abs(p.d1) + eps), 0.0, 1.0)
    single = np.where(p.count == 1, SINGLE_CANDIDATE_CERTAINTY, 0.0)
    return np.where(p.count >= 2, gap, single)


def batch_certainty(distances: Any, mask: Any = None, *, eps: float = DEFAULT_EPS) -> np.ndarray:
    """Eq. 3 per row (see :func:`compassnav.reward.certainty`)."""
    check_params(DEFAULT_TAU, DEFAULT_BETA_MAX, eps)
    d = np.asarray(distances, dtype=np.float64)
    no_choice = np.full(d.shape[0] if d.ndim == 2 else 0, NO_CHOICE)
    return _certainty(_prepare(d, no_choice, mask), eps)


def batch_gap_aware(
    distances: Any,
    choices: Any,
    mask: Any = None,
    *,
    tau: float = DEFAULT_TAU,
    beta_max: float = DEFAULT_BETA_MAX,
    eps: float = DEFAULT_EPS,
) -> np.ndarray:
    """Eq. 4 per row (see :func:`compassnav.reward.gap_aware_reward`)."""
    check_params(tau, beta_max, eps)
    p = _prepare(distances, choices, mask)
    if p.dd.shape[1] == 0:
        return np.zeros(p.dd.shape[0])
    shift = np.where(p.count > 0, p.d1, 0.0)
    with np.errstate(all="ignore"):
        z = np.exp(-(p.dd - shift[:, None]) / tau)
        total = z.sum(axis=1)
        s = z[p.rows, p.cols] / np.where(total > 0, total, 1.0)
    bonus = beta_max * _certainty(p, eps) * (p.d_choice == p.d1)
    return np.where(p.valid, np.clip(s + bonus, 0.0, 1.0), 0.0)


def batch_binary(distances: Any, choices: Any, mask: Any = None) -> np.ndarray:
    """The binary baseline per row (see :func:`compassnav.reward.binary_reward`)."""
    p = _prepare(distances, choices, mask)
    return np.where(p.valid & (p.d_choice == p.d1), 1.0, 0.0)


def batch_minmax(distances: Any, choices: Any, mask: Any = None) -> np.ndarray:
    """The min-max baseline per row (see :func:`compassnav.reward.minmax_reward`)."""
    p = _prepare(distances, choices, mask)
    if p.dd.shape[1] == 0:
        return np.zeros(p.dd.shape[0])
    d_max = np.where(np.isfinite(p.dd), p.dd, -np.inf).max(axis=1)
    with np.errstate(all="ignore"):
        span = d_max - p.d1
        direct = (d_max - p.d_choice) / span
        halves = (d_max / 2 - p.d_choice / 2) / (d_max / 2 - p.d1 / 2)
        value = np.where(np.isfinite(span), direct, halves)
    value = np.where(d_max == p.d1, 1.0, np.clip(value, 0.0, 1.0))
    return np.where(p.valid, value, 0.0)


def batch_accuracy(
    distances: Any, choices: Any, config: RewardConfig, mask: Any = None
) -> np.ndarray:
    """The accuracy reward that ``config.kind`` selects, per row."""
    if config.kind == "gap_aware":
        return batch_gap_aware(
            distances, choices, mask, tau=config.tau, beta_max=config.beta_max, eps=config.eps
        )
    if config.kind == "binary":
        return batch_binary(distances, choices, mask)
    return batch_minmax(distances, choices, mask)
