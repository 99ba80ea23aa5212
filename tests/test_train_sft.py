"""SFT on the tiny model: the loss falls, the answer format is learnt, a killed run resumes.

Seeded and small (a fixed toy set, a ~300k-parameter model); the learning rate is far above
the paper's 2e-4 because a model trained from scratch must learn the format in a few steps.
"""

from __future__ import annotations

import json
from pathlib import Path

import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)
from transformers import TrainerCallback  # noqa: E402

from compassnav.config import load_config  # noqa: E402
from compassnav.train.config import SFTConfig  # noqa: E402
from compassnav.train.toy import write_toy_rft_set  # noqa: E402

FAST = ["target=action-only", "lora.enabled=false", "learning_rate=2e-2", "per_device_train_batch_size=4",
        "gradient_accumulation_steps=1", "progress_bar=false"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    from compassnav.train.tiny import build_tiny_model

    return build_tiny_model(tmp_path_factory.mktemp("tiny") / "model", seed=0)


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> Path:
    return write_toy_rft_set(tmp_path_factory.mktemp("toy") / "rft", samples=8, best=1)


@pytest.mark.slow
def test_sft_loss_falls_and_the_answer_format_is_learnt(tmp_path: Path, tiny: Path, toy: Path) -> None:
    from compassnav.models.generation import GenerationConfig
    from compassnav.train.evaluate import evaluate_models
    from compassnav.train.metrics import read_metrics
    from compassnav.train.sft import run_sft

    cfg = load_config(SFTConfig, None, [*FAST, "max_steps=40", "save_steps=100"])
    summary = run_sft(cfg, toy, tiny, tmp_path / "run")
    losses = [r["loss"] for r in read_metrics(tmp_path / "run")]
    assert len(losses) == 40 and summary["global_step"] == 40
    assert sum(losses[-4:]) / 4 < 0.25 * sum(losses[:4]) / 4, losses
    ev = evaluate_models({"base": tiny, "sft": Path(summary["merged"])}, toy, generation=GenerationConfig(max_new_tokens=10, masked=False))
    assert ev["base"]["format_rate"] == 0.0
    assert ev["sft"]["format_rate"] >= 0.9 and ev["sft"]["invalid_rate"] <= 0.1, ev


class _Kill(TrainerCallback):
    """Stops the process-equivalent at a step, after the checkpoint before it was written."""

    def __init__(self, at: int) -> None:
        self.at = at

    def on_step_end(self, args, state, control, **kwargs):
        if state.global_step == self.at:
            raise KeyboardInterrupt(f"killed at step {self.at}")


def test_resume_after_kill_continues_the_step_count_and_the_curve(tmp_path: Path, tiny: Path, toy: Path) -> None:
    from compassnav.train.metrics import read_metrics
    from compassnav.train.runs import RunDirError, checkpoint_to_resume
    from compassnav.train.sft import build_sft_trainer, run_sft

    cfg = load_config(SFTConfig, None, [*FAST, "max_steps=4", "save_steps=2", "logging_steps=1", "merge=false"])
    out = tmp_path / "run"
    trainer, _ = build_sft_trainer(cfg, toy, tiny, out)
    trainer.add_callback(_Kill(3))
    with pytest.raises(KeyboardInterrupt):
        trainer.train()
    assert checkpoint_to_resume(out).endswith("checkpoint-2")
    with pytest.raises(RunDirError, match="--resume"):
        run_sft(cfg, toy, tiny, out)  # a used directory is not overwritten silently
    summary = run_sft(cfg, toy, tiny, out, resume=True)
    assert summary["global_step"] == 4
    assert [r["step"] for r in read_metrics(out)] == [1, 2, 3, 4]  # step 3 logged once, after resume
    state = json.loads((Path(checkpoint_to_resume(out)) / "trainer_state.json").read_text())
    assert state["global_step"] == 4
