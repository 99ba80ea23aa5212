"""The CPU training path of ``make demo``: tiny model, action-only SFT, a few GRPO steps,
and an offline decision evaluation of base / SFT / RFT side by side on a held-out set
(decisions from other scenes than the training data: the demo generates them from val
houses), naming the set it scored and flagging it if it shares scenes with the training.

The settings are the recipe's with the sizes and learning rates shrunk so a CPU finishes
in about a minute (a tiny model from scratch needs a large learning rate to learn the
answer format in a few steps); the figures show the pipeline runs end to end, not what
the 7B recipe reaches.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

from compassnav.config import load_config
from compassnav.train.config import RFTConfig, SFTConfig

DEMO_SUMMARY = "training_demo.json"
DEMO_SAMPLES = 24
DEMO_EVAL_SAMPLES = 48
"""At most this many held-out decisions are scored, in the set's order (the demo's held-out
set holds ~25 at its default view: all of them, from both val houses)."""
DEMO_ANSWER_TOKENS = 12
"""Tokens per answer in the demo's evaluation: enough for <answer>k</answer> on CPU (the full
budget, 2,024 tokens, is for real models)."""
SFT_OVERRIDES = [
    "target=action-only", "lora.enabled=false", "learning_rate=2e-2", "max_steps=60",
    "per_device_train_batch_size=4", "gradient_accumulation_steps=1", "save_steps=30", "progress_bar=false",
]
RFT_OVERRIDES = [
    "reward.kind=gap_aware", "max_steps=8", "global_batch_size=2", "per_device_train_batch_size=10",
    "max_completion_length=8", "learning_rate=5e-4", "lora.enabled=false", "save_steps=8",
    "progress_bar=false",
]


def run_training_demo(rft_dataset: Path, out: Path, *, heldout: Path, sft_overrides: list[str] | None = None,
                      rft_overrides: list[str] | None = None) -> dict[str, Any]:
    """Train tiny SFT then RFT on ``rft_dataset`` under ``out`` and score base / SFT / RFT on
    ``heldout`` (a set from other scenes); returns the summary, whose ``scored`` names that
    set and what it is to the models (held-out, or the training scenes it shares).

    A finished demo in ``out`` is returned as is; an unfinished one (or one from before
    held-out scoring) is redone. ``sft_overrides`` / ``rft_overrides`` are ``--set`` style
    overrides on top of the demo's.
    """
    from compassnav.models.generation import GenerationConfig
    from compassnav.train.evaluate import evaluate_models, scored_set
    from compassnav.train.rft import run_rft
    from compassnav.train.sft import run_sft
    from compassnav.train.tiny import build_tiny_model

    out = Path(out)
    done = out / DEMO_SUMMARY
    if done.is_file():
        finished = json.loads(done.read_text())
        if "scored" in finished:
            return finished
    for sub in ("tiny", "sft", "rft"):
        shutil.rmtree(out / sub, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    base = build_tiny_model(out / "tiny", seed=0)
    timings["tiny_model_s"] = time.perf_counter() - t0

    t = time.perf_counter()
    sft_cfg = load_config(SFTConfig, None, [*SFT_OVERRIDES, f"max_samples={DEMO_SAMPLES}", *(sft_overrides or [])])
    sft = run_sft(sft_cfg, rft_dataset, base, out / "sft")
    timings["sft_s"] = time.perf_counter() - t

    t = time.perf_counter()
    rft_cfg = load_config(RFTConfig, None, [*RFT_OVERRIDES, f"max_samples={DEMO_SAMPLES}", *(rft_overrides or [])])
    rft = run_rft(rft_cfg, rft_dataset, Path(sft["merged"]), out / "rft")
    timings["rft_s"] = time.perf_counter() - t

    t = time.perf_counter()
    models = {"base": base, "sft": Path(sft["merged"]), "rft": Path(rft["merged"])}
    free = GenerationConfig(max_new_tokens=DEMO_ANSWER_TOKENS, masked=False)
    scored = scored_set(models, heldout, DEMO_EVAL_SAMPLES)
    evaluation = evaluate_models(models, heldout, max_samples=DEMO_EVAL_SAMPLES, generation=free)
    masked = evaluate_models(models, heldout, max_samples=DEMO_EVAL_SAMPLES,
                             generation=free.model_copy(update={"masked": True}))
    for name, m in masked.items():
        evaluation[name]["top1_agreement_masked"] = m["top1_agreement"]
        evaluation[name]["mean_reward_masked"] = m["mean_reward"]
    timings["evaluate_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t0

    rows = [json.loads(line) for line in (out / "rft" / "metrics.jsonl").read_text().splitlines()]
    summary = {
        "scored": scored.to_json(),
        "evaluation": evaluation,
        "sft_loss": [r.get("loss") for r in (json.loads(x) for x in (out / "sft" / "metrics.jsonl").read_text().splitlines())],
        "rft_reward": [r.get("reward") for r in rows],
        "timings": {k: round(v, 1) for k, v in timings.items()},
        "runs": {"base": str(base), "sft": str(out / "sft"), "rft": str(out / "rft")},
    }
    done.write_text(json.dumps(summary, indent=2))
    return summary


def format_table(summary: dict[str, Any]) -> str:
    """Plain-text side-by-side table of the evaluation, under the set it scored
    (``held-out: 25 decisions from 2 val scenes``) and any warning that it is not held-out."""
    scored = summary["scored"]
    lines = [scored["description"], *(f"warning: {w}" for w in scored["warnings"])]
    lines.append(f"{'model':<6} {'top-1':>7} {'reward':>7} {'invalid':>8} {'top-1 masked':>13}")
    for name, m in summary["evaluation"].items():
        lines.append(f"{name:<6} {m['top1_agreement']:>7.2f} {m['mean_reward']:>7.3f} {m['invalid_rate']:>8.2f}"
                     f" {m['top1_agreement_masked']:>13.2f}")
    return "\n".join(lines)
