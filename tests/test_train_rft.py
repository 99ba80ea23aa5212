"""GRPO on the tiny model: the distances reach the reward from the dataset column in a real
trainer step, and the mean reward rises on a fixed toy set."""

from __future__ import annotations

from pathlib import Path

import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)

from compassnav.config import load_config  # noqa: E402
from compassnav.reward.adapters.trl import make_trl_reward_func  # noqa: E402
from compassnav.train.config import RFTConfig, SFTConfig  # noqa: E402
from compassnav.train.toy import write_toy_rft_set  # noqa: E402

GRPO = ["global_batch_size=2", "per_device_train_batch_size=10", "max_completion_length=8", "lora.r=8",
        "lora.alpha=16", "save_steps=100", "progress_bar=false", "seed=0"]


@pytest.fixture(scope="module")
def sft_model(tmp_path_factory) -> Path:
    """A tiny model SFT-ed (action-only) on answers spread over ids 1-3: it writes the format
    but does not know which id is best."""
    from compassnav.train.sft import run_sft
    from compassnav.train.tiny import build_tiny_model

    root = tmp_path_factory.mktemp("rft")
    tiny = build_tiny_model(root / "tiny", seed=0)
    mix = write_toy_rft_set(root / "mix", samples=12, best=None)
    cfg = load_config(SFTConfig, None, ["target=action-only", "lora.enabled=false", "learning_rate=2e-2",
                                        "max_steps=40", "per_device_train_batch_size=4",
                                        "gradient_accumulation_steps=1", "save_steps=100", "progress_bar=false"])
    return Path(run_sft(cfg, mix, tiny, root / "sft")["merged"])


@pytest.fixture(scope="module")
def best1(tmp_path_factory) -> Path:
    return write_toy_rft_set(tmp_path_factory.mktemp("best1") / "rft", samples=8, seed=1, best=1)


@pytest.mark.slow
def test_distances_reach_the_reward_from_the_dataset_column(tmp_path: Path, sft_model: Path, best1: Path) -> None:
    from compassnav.train.datasets import rft_rows
    from compassnav.train.metrics import read_metrics
    from compassnav.train.rft import build_rft_trainer

    calls: list[dict] = []
    inner = make_trl_reward_func(component="overall")

    def spy(prompts=None, completions=None, completion_ids=None, **columns):
        calls.append({"distances": list(columns["distances"]), "ids": list(columns["sample_id"]),
                      "n": len(completions)})
        return inner(prompts=prompts, completions=completions, completion_ids=completion_ids, **columns)

    spy.__name__ = "compassnav_spy_overall"
    cfg = load_config(RFTConfig, None, [*GRPO, "max_steps=1"])
    trainer, _ = build_rft_trainer(cfg, best1, sft_model, tmp_path / "run", reward_funcs=[spy])
    trainer.train()
    truth = {r["sample_id"]: r["distances"] for r in rft_rows(best1)}
    assert calls and calls[0]["n"] == cfg.completions_per_step == 10
    for call in calls:
        assert len(call["distances"]) == len(call["ids"]) == call["n"]
        for sid, dist in zip(call["ids"], call["distances"], strict=True):
            assert list(dist) == truth[sid]  # the row's own distance vector, for every completion
    row = read_metrics(tmp_path / "run")[0]
    assert row["step"] == 1 and {"reward", "reward_overall_mean", "reward_overall_std", "kl", "completion_length", "lr"} <= set(row)


@pytest.mark.slow
def test_grpo_mean_reward_rises_on_a_fixed_toy_set(tmp_path: Path, sft_model: Path, best1: Path) -> None:
    """Full fine-tune (KL against a frozen copy of the SFT model): the training reward
    rises, and the policy learns the nearest candidate (masked greedy decoding)."""
    from compassnav.models.generation import GenerationConfig
    from compassnav.train.evaluate import evaluate_models
    from compassnav.train.metrics import read_metrics
    from compassnav.train.rft import run_rft

    cfg = load_config(RFTConfig, None, [*GRPO, "max_steps=12", "learning_rate=1e-3", "lora.enabled=false"])
    summary = run_rft(cfg, best1, sft_model, tmp_path / "run")
    rows = read_metrics(tmp_path / "run")
    rewards = [r["reward"] for r in rows]
    assert len(rewards) == 12
    assert {"reward_accuracy_mean", "reward_accuracy_std", "reward_format_mean", "reward_format_std"} <= set(rows[0])
    first, last = sum(rewards[:4]) / 4, sum(rewards[-4:]) / 4
    assert last > first + 0.05, rewards
    ev = evaluate_models({"sft": sft_model, "rft": Path(summary["merged"])}, best1,
                         generation=GenerationConfig(max_new_tokens=8, masked=True))
    assert ev["rft"]["top1_agreement"] > ev["sft"]["top1_agreement"] + 0.3, ev
    assert ev["rft"]["mean_reward"] > ev["sft"]["mean_reward"], ev
