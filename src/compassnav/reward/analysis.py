"""The numbers behind the paper's reward figures (numpy only; plotting lives in the CLI).

* Figure 4: three scenarios (decisive, ambiguous, indistinguishable) and the reward of
  the best, second-best and worst action under binary, min-max and gap-aware. The
  distance vectors are chosen so that, under the paper's tau = 0.5 and beta_max = 1.0,
  the decisive case shows the paper's 1.00 vs 0.12 margin and the indistinguishable
  case (four equal options) gives 0.25.
* Figure 6 (left): the best-minus-second-best gap-aware reward over a grid of
  tau x beta_max, for a high- and a low-certainty scenario.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compassnav.reward.batched import batch_gap_aware
from compassnav.reward.config import RewardConfig
from compassnav.reward.functions import binary_reward, certainty, gap_aware_reward, minmax_reward


@dataclass(frozen=True)
class Scenario:
    """A decision point for the analysis: candidate distances (metres), id = index."""

    name: str
    title: str
    distances: tuple[float, ...]


DECISIVE = Scenario("decisive", "A: decisive", (1.0, 2.0, 10.0))
"""One clearly best action (g = 1): gap-aware gives 1.00 vs 0.12 (min-max 1.00 vs 0.89)."""
AMBIGUOUS = Scenario("ambiguous", "B: ambiguous", (2.0, 2.2, 6.0))
"""Two nearly equal actions (g = 0.1): similar, non-extreme gap-aware scores."""
INDISTINGUISHABLE = Scenario("indistinguishable", "C: indistinguishable", (3.0, 3.0, 3.0, 3.0))
"""Four equal actions: gap-aware 0.25 each where binary and min-max give 1.0."""
FIGURE4_SCENARIOS = (DECISIVE, AMBIGUOUS, INDISTINGUISHABLE)

HIGH_CERTAINTY = DECISIVE
LOW_CERTAINTY = AMBIGUOUS
"""Figure 6-left's two scenarios."""

DEFAULT_TAU_GRID = tuple(round(0.1 * k, 1) for k in range(1, 11))
DEFAULT_BETA_GRID = tuple(0.25 * k for k in range(9))
"""tau 0.1..1.0 and beta_max 0..2, spanning the paper's sweeps (T 0.2/0.5/0.8, B 0.5/1.0/1.5)."""

RANKS = ("best", "second", "worst")


@dataclass(frozen=True)
class RankedReward:
    """One bar group of Figure 4: a scenario's action of a given rank and its rewards."""

    scenario: str
    rank: str
    candidate: int
    distance: float
    binary: float
    minmax: float
    gap_aware: float


def ranked_candidates(distances: Sequence[float]) -> dict[str, int]:
    """Ids of the best, second-best and worst candidates (stable order on ties)."""
    order = sorted(range(len(distances)), key=lambda i: (distances[i], i))
    return {"best": order[0], "second": order[1] if len(order) > 1 else order[0], "worst": order[-1]}


def figure4_rows(
    config: RewardConfig | None = None, scenarios: Sequence[Scenario] = FIGURE4_SCENARIOS
) -> list[RankedReward]:
    """The rewards of Figure 4 for each scenario and rank."""
    cfg = config or RewardConfig()
    rows = []
    for sc in scenarios:
        for rank, cid in ranked_candidates(sc.distances).items():
            rows.append(
                RankedReward(
                    scenario=sc.name,
                    rank=rank,
                    candidate=cid,
                    distance=sc.distances[cid],
                    binary=binary_reward(sc.distances, cid),
                    minmax=minmax_reward(sc.distances, cid),
                    gap_aware=gap_aware_reward(
                        sc.distances, cid, tau=cfg.tau, beta_max=cfg.beta_max, eps=cfg.eps
                    ),
                )
            )
    return rows


def gap_heatmap(
    scenario: Scenario,
    taus: Sequence[float] = DEFAULT_TAU_GRID,
    betas: Sequence[float] = DEFAULT_BETA_GRID,
    eps: float = RewardConfig().eps,
) -> np.ndarray:
    """Gap-aware reward of the best minus the second-best action, shape (len(betas), len(taus))."""
    ranks = ranked_candidates(scenario.distances)
    d = np.array([scenario.distances, scenario.distances])
    choices = np.array([ranks["best"], ranks["second"]])
    out = np.empty((len(betas), len(taus)))
    for i, beta in enumerate(betas):
        for j, tau in enumerate(taus):
            best, second = batch_gap_aware(d, choices, tau=tau, beta_max=beta, eps=eps)
            out[i, j] = best - second
    return out


def summary_markdown(rows: Sequence[RankedReward], config: RewardConfig) -> str:
    """A short report: the scenarios' vectors, their certainty, and the Figure 4 table."""
    lines = [
        "# Gap-aware hybrid reward: analysis",
        "",
        f"Parameters: tau = {config.tau}, beta_max = {config.beta_max}, eps = {config.eps} "
        "(paper §4.2, eqs. 2-4; Table 5).",
        "",
        "## Scenarios (Figure 4)",
        "",
    ]
    for sc in FIGURE4_SCENARIOS:
        g = certainty(sc.distances, eps=config.eps)
        lines.append(f"- **{sc.title}**: distances {list(sc.distances)} m, certainty g = {g:.2f}")
    lines += [
        "",
        "| scenario | action | distance (m) | binary | min-max | gap-aware |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.scenario} | {r.rank} | {r.distance:.2f} | {r.binary:.2f} | "
            f"{r.minmax:.2f} | {r.gap_aware:.2f} |"
        )
    lines += [
        "",
        "Decisive: gap-aware separates best from second-best sharply; min-max barely does.",
        "Ambiguous: gap-aware gives close, non-extreme scores; binary zeroes a viable choice.",
        "Indistinguishable: binary and min-max give a misleading 1.0 for a random guess;",
        "gap-aware gives 1/n.",
        "",
        "Figure 6-left (`gap_heatmaps.png`): best-minus-second reward over tau x beta_max; "
        "the reward gap is large when certainty is high and moderate when it is low.",
        "",
    ]
    return "\n".join(lines)
