"""A figure over seeds: mean, standard deviation and a 95% bootstrap interval.

Each seed contributes per-item values (held-out decisions, or episodes). The figure is the
mean of the seeds' means; its spread is the standard deviation of those means (how much
training seeds move it); its interval is a two-level percentile bootstrap (resample the
seeds, then the items within each resampled seed), so it holds both the training-seed and
the finite-sample uncertainty. With one seed it is the ordinary bootstrap over items.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compassnav.eval.decisions import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CI_LEVEL


@dataclass(frozen=True)
class Figure:
    mean: float
    std: float
    ci: tuple[float, float] | None
    seeds: int
    items: int
    """Items per seed (the smallest, when they differ)."""

    def cell(self, digits: int = 3) -> str:
        """``0.407 ± 0.012 [0.36, 0.45]`` (no ± with one seed, no interval without one)."""
        text = f"{self.mean:.{digits}f}"
        if self.seeds > 1:
            text += f" ± {self.std:.{digits}f}"
        if self.ci is not None:
            text += f" [{self.ci[0]:.{digits - 1}f}, {self.ci[1]:.{digits - 1}f}]"
        return text


def over_seeds(per_seed: list[list[float]], resamples: int = BOOTSTRAP_RESAMPLES,
               seed: int = BOOTSTRAP_SEED) -> Figure | None:
    """The :class:`Figure` of ``per_seed`` (one list of item values per seed; None when no
    seed has a value)."""
    groups = [np.asarray(v, dtype=np.float64) for v in per_seed if len(v)]
    if not groups:
        return None
    means = np.array([g.mean() for g in groups])
    std = float(means.std(ddof=1)) if len(means) > 1 else 0.0
    ci = None
    if sum(len(g) for g in groups) >= 2:
        rng = np.random.default_rng(seed)
        boot = np.empty(resamples)
        for b in range(resamples):
            picked = rng.integers(0, len(groups), size=len(groups))
            boot[b] = np.mean([groups[i][rng.integers(0, len(groups[i]), size=len(groups[i]))].mean() for i in picked])
        tail = (1.0 - CI_LEVEL) / 2.0
        ci = (float(np.quantile(boot, tail)), float(np.quantile(boot, 1.0 - tail)))
    return Figure(float(means.mean()), std, ci, len(groups), min(len(g) for g in groups))
