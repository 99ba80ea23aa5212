"""A learned Stop Agent end to end on the tiny model: GenData writes stop samples, SFT trains
navigation and stop answers in one model, and ``eval run --stop local:DIR`` asks it at
every decision and logs its answers (accuracy is not the point at this scale)."""

from __future__ import annotations

import json
from pathlib import Path

import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)
from typer.testing import CliRunner  # noqa: E402

from compassnav.cli.main import app  # noqa: E402
from compassnav.config import load_config  # noqa: E402
from compassnav.data.config import GenDataConfig  # noqa: E402
from compassnav.data.generate import generate_dataset  # noqa: E402
from compassnav.data.manifest import iter_stop_samples, read_manifest  # noqa: E402
from compassnav.policy.base import parse_choice  # noqa: E402
from compassnav.policy.stop import STOP_IDS  # noqa: E402
from compassnav.train.config import SFTConfig  # noqa: E402
from compassnav.train.datasets import sft_mix  # noqa: E402

FAST = ["target=action-only", "lora.enabled=false", "learning_rate=2e-2", "per_device_train_batch_size=4",
        "gradient_accumulation_steps=1", "progress_bar=false", "save_steps=100"]


@pytest.fixture(scope="module")
def stopset(tmp_path_factory) -> Path:
    cfg = load_config(GenDataConfig, None, ["sim.camera.res_factor=12", "split=val", "units_per_shard=2"])
    out = tmp_path_factory.mktemp("stopset") / "rft"
    generate_dataset(cfg, episodes=4, seed=0, out=out)
    return out


def test_sft_rows_mix_navigation_and_stop_answers(stopset: Path) -> None:
    counts = read_manifest(stopset)["counts"]
    mix = sft_mix(stopset, "action-only")
    assert mix.navigation == counts["samples"] and mix.stop == counts["stop_positives"] + counts["stop_negatives"] > 0
    assert mix.stop_positives == counts["stop_positives"] and len(mix.rows) == mix.navigation + mix.stop
    stops = list(iter_stop_samples(stopset))
    for row, s in zip(mix.rows[mix.navigation:], stops, strict=True):
        text = row["completion"][0]["content"][0]["text"]
        assert parse_choice(text, STOP_IDS) == s.label  # what the Stop Agent's parser reads
        assert row["prompt"][0]["content"][0]["text"] == s.system_prompt and row["images"] == [s.image]
    excluded = sft_mix(stopset, "action-only", stop="exclude")
    assert excluded.stop == 0 and excluded.rows == mix.rows[:mix.navigation]
    assert sft_mix(stopset, "action-only", max_samples=2).counts()["stop_rows"] == 2


@pytest.mark.slow
def test_a_checkpoint_trained_on_stop_samples_is_the_eval_stop_agent(stopset: Path, tmp_path: Path) -> None:
    from compassnav.train.sft import run_sft
    from compassnav.train.tiny import build_tiny_model

    tiny = build_tiny_model(tmp_path / "tiny", seed=0)
    summary = run_sft(load_config(SFTConfig, None, [*FAST, "max_steps=4"]), stopset, tiny, tmp_path / "sft")
    assert summary["global_step"] == 4 and summary["rows"]["stop_rows"] > 0
    assert json.loads((tmp_path / "sft" / "summary.json").read_text())["rows"] == summary["rows"]
    model = summary["merged"]
    run = tmp_path / "eval"
    res = CliRunner().invoke(app, ["eval", "run", "--episodes", "1", "--policy", f"local:{model}",
                                   "--stop", f"local:{model}", "--out", str(run), "--no-progress",
                                   "--set", "sim.camera.width=96", "--set", "sim.camera.height=72",
                                   "--set", "rules.max_decisions=2", "--set", "local.max_new_tokens=12"])
    assert res.exit_code == 0, res.output
    steps = [json.loads(line) for f in sorted(run.glob("episodes/*/steps.jsonl")) for line in f.read_text().splitlines()]
    assert steps and all("stop_response" in s and isinstance(s["stop_parsed"], bool) for s in steps)
    results = json.loads((run / "results.json").read_text())
    assert results["overall"]["stop_calls"] >= 1
