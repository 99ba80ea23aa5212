"""Offline decision evaluation on held-out Compass-Data (the paper's "decision
understanding", no simulator in the loop).

Each RFT sample (``compassnav.data.writer.iter_samples``) is one decision: the policy sees
the sample's image and prompt and answers; the answer is scored against the sample's
dense distances:

* ``top1``: the chosen id is the sample's ``optimal_id`` (the oracle's argmin);
* ``reward``: the gap-aware hybrid reward of the choice (``compassnav.reward``, the
  accuracy reward of :class:`~compassnav.reward.config.RewardConfig`'s defaults; 0 when invalid);
* ``regret_m``: d_chosen - d_best in metres, over valid answers that chose a reachable
  candidate (``regret_samples`` says how many);
* ``invalid_rate``: answers that named no offered id.

Reported overall, per goal category and per certainty bucket (g_t edges
:data:`CERTAINTY_EDGES`: the paper's ambiguity threshold 0.1, then 0.5).
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from compassnav.data.schema import RFTSample
from compassnav.decision.actions import Candidate, PolarAction
from compassnav.eval.config import EvalConfig
from compassnav.eval.store import write_json
from compassnav.policy.base import Policy, PolicyInput, Prompt
from compassnav.policy.spec import POLICY_KINDS, make_policy, parse_spec
from compassnav.reward.config import RewardConfig
from compassnav.reward.functions import accuracy_reward

CERTAINTY_EDGES = (0.1, 0.5)
SUMMARY_FILE = "decisions.json"
SAMPLES_FILE = "decisions.jsonl"


def certainty_bucket(g: float) -> str:
    lo = 0.0
    for hi in CERTAINTY_EDGES:
        if g < hi:
            return f"[{lo:g}, {hi:g})"
        lo = hi
    return f"[{lo:g}, 1]"


def _rgb(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def sample_input(s: RFTSample) -> PolicyInput:
    cands = [Candidate(c.id, PolarAction(c.r, c.theta), tuple(c.landing), c.explored) for c in s.candidates]
    goal = _rgb(s.goal_image) if s.goal_image else None
    return PolicyInput(_rgb(s.image), Prompt(s.system_prompt, s.user_prompt), cands, s.distances, goal)


def score_sample(s: RFTSample, choice: int | None, reward: RewardConfig) -> dict[str, Any]:
    dists = s.distances
    best = min(d for d in dists if d is not None)
    chosen = dists[choice] if choice is not None and 0 <= choice < len(dists) else None
    return {
        "sample_id": s.sample_id, "category": s.goal, "certainty": s.certainty,
        "bucket": certainty_bucket(s.certainty), "optimal_id": s.optimal_id, "choice": choice,
        "invalid": choice is None, "top1": choice == s.optimal_id,
        "reward": accuracy_reward(dists, choice, reward) if choice is not None else 0.0,
        "regret_m": None if chosen is None else float(chosen - best),
    }


BOOTSTRAP_RESAMPLES = 2000
"""Resamples of the 95% percentile bootstrap interval of a mean over decisions."""
BOOTSTRAP_SEED = 20260
"""Fixed, so an interval is the same on every run of the same rows."""
CI_LEVEL = 0.95


def bootstrap_ci(values: list[float], resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED) -> list[float] | None:
    """The ``CI_LEVEL`` percentile bootstrap interval ``[lo, hi]`` of the mean of ``values``
    (None for fewer than two values): how far a figure over a few hundred held-out decisions
    can move, so two rows are compared by their intervals, not their means."""
    if len(values) < 2:
        return None
    arr = np.asarray(values, dtype=np.float64)
    idx = np.random.default_rng(seed).integers(0, len(arr), size=(resamples, len(arr)))
    means = arr[idx].mean(axis=1)
    tail = (1.0 - CI_LEVEL) / 2.0
    return [float(np.quantile(means, tail)), float(np.quantile(means, 1.0 - tail))]


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    regrets = [r["regret_m"] for r in rows if r["regret_m"] is not None]
    return {
        "samples": n,
        "top1": sum(r["top1"] for r in rows) / n if n else 0.0,
        "top1_ci95": bootstrap_ci([float(r["top1"]) for r in rows]),
        "reward": sum(r["reward"] for r in rows) / n if n else 0.0,
        "reward_ci95": bootstrap_ci([float(r["reward"]) for r in rows]),
        "regret_m": sum(regrets) / len(regrets) if regrets else 0.0,
        "regret_samples": len(regrets),
        "invalid_rate": sum(r["invalid"] for r in rows) / n if n else 0.0,
    }


def summarize_by(rows: list[dict[str, Any]], key: str) -> dict[str, Any]:
    """:func:`summarize` per value of ``key`` (``category``, ``bucket``)."""
    return {k: summarize([r for r in rows if r[key] == k]) for k in sorted({r[key] for r in rows})}


def score_policy(policy: Policy, samples: Iterable[RFTSample], reward: RewardConfig | None = None,
                 limit: int | None = None) -> list[dict[str, Any]]:
    reward = reward if reward is not None else RewardConfig()
    rows = []
    for i, s in enumerate(samples):
        if limit is not None and i >= limit:
            break
        policy.begin_episode(s.sample_id)
        out = policy.act(sample_input(s))
        rows.append({**score_sample(s, out.choice, reward), "response": out.text})
    return rows


def evaluate_decisions(dataset: str | Path, cfg: EvalConfig, out: str | Path, limit: int | None = None) -> dict[str, Any]:
    """Score ``cfg.policy`` on every sample of ``dataset``; writes ``decisions.json`` (the
    summary) and ``decisions.jsonl`` (one line per sample) into ``out``."""
    from compassnav.data.writer import iter_samples  # noqa: PLC0415

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    policy = make_policy(parse_spec(cfg.policy, POLICY_KINDS), seed=cfg.seed, openai_cfg=cfg.openai,
                         local_cfg=cfg.local, cache_path=out / "cache.jsonl")
    try:
        rows = score_policy(policy, iter_samples(dataset), limit=limit)
    finally:
        policy.close()
    if not rows:
        raise ValueError(f"{dataset} holds no samples")
    (out / SAMPLES_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    summary = {"dataset": str(dataset), "policy": cfg.policy, "overall": summarize(rows),
               "per_category": summarize_by(rows, "category"), "per_certainty": summarize_by(rows, "bucket")}
    write_json(out / SUMMARY_FILE, summary)
    return summary
