"""The training demo hook ``make demo`` calls: tiny SFT, a few GRPO steps, side-by-side
evaluation on a held-out set (other scenes) that the summary names, and a rerun that
returns the finished summary."""

from __future__ import annotations

from pathlib import Path

import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)


@pytest.mark.slow
def test_training_demo_runs_and_reports_base_sft_rft(tmp_path: Path) -> None:
    from compassnav.train.demo import format_table, run_training_demo
    from compassnav.train.toy import write_toy_rft_set

    data = write_toy_rft_set(tmp_path / "rft", samples=12, best=None, scene_id="procedural/train/00000")
    held = write_toy_rft_set(tmp_path / "held", samples=10, seed=1, best=None, scene_id="procedural/val/00001")
    out = tmp_path / "demo"
    summary = run_training_demo(data, out, heldout=held, sft_overrides=["max_steps=20"], rft_overrides=["max_steps=2"])
    assert set(summary["evaluation"]) == {"base", "sft", "rft"}
    for m in summary["evaluation"].values():
        assert {"top1_agreement", "mean_reward", "invalid_rate", "top1_agreement_masked"} <= set(m)
    assert len(summary["sft_loss"]) == 20 and len(summary["rft_reward"]) == 2
    assert summary["sft_loss"][-1] < summary["sft_loss"][0]
    assert summary["evaluation"]["base"]["invalid_rate"] == 1.0
    assert "top-1 masked" in format_table(summary)
    # scored on the held-out set, and says so (it used to score the first 16 training samples)
    scored = summary["scored"]
    assert (scored["set"], scored["splits"], scored["scene_ids"]) == ("held-out", ["val"], ["procedural/val/00001"])
    assert scored["samples"] == 10 and all(m["samples"] == 10 for m in summary["evaluation"].values())
    assert scored["shared_scenes"] == {"base": None, "sft": [], "rft": []} and scored["warnings"] == []
    assert format_table(summary).splitlines()[0] == "held-out: 10 decisions from 1 val scene"
    assert run_training_demo(data, out, heldout=held) == summary  # finished: returned, not retrained
