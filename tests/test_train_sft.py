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


def test_a_resumed_full_fine_tune_ends_with_the_weights_of_an_uninterrupted_run(
        tmp_path: Path, tiny: Path, toy: Path) -> None:
    """transformers writes checkpoints in the hub layout (``model.layers.*``) and resumed them
    onto ``model.language_model.layers.*`` non-strictly: a resumed full fine-tune went on from
    the base weights. The resumed run must end bit for bit where the uninterrupted one does."""
    from safetensors.torch import load_file

    from compassnav.train.sft import build_sft_trainer, run_sft

    cfg = load_config(SFTConfig, None, [*FAST, "max_steps=4", "save_steps=2", "logging_steps=1"])
    whole = run_sft(cfg, toy, tiny, tmp_path / "whole")
    trainer, _ = build_sft_trainer(cfg, toy, tiny, tmp_path / "killed")
    trainer.add_callback(_Kill(3))
    with pytest.raises(KeyboardInterrupt):
        trainer.train()
    resumed = run_sft(cfg, toy, tiny, tmp_path / "killed", resume=True)
    a = load_file(str(Path(whole["merged"]) / "model.safetensors"))
    b = load_file(str(Path(resumed["merged"]) / "model.safetensors"))
    base = load_file(str(tiny / "model.safetensors"))
    assert a.keys() == b.keys()
    assert all((a[k] == b[k]).all() for k in a), [k for k in a if not (a[k] == b[k]).all()][:5]
    assert any((a[k] != base[k]).any() for k in a)  # it did train



def test_a_diverging_run_fails_in_one_line_naming_the_step(tmp_path: Path, tiny: Path, toy: Path) -> None:
    """learning_rate=1e300 used to end with exit 0 and a model of NaNs."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    out = tmp_path / "run"
    sets = [s for item in FAST if not item.startswith("learning_rate") for s in ("--set", item)]
    res = CliRunner().invoke(app, ["train", "sft", "--data", str(toy), "--model", str(tiny), "--out", str(out),
                                   *sets, "--set", "learning_rate=1e300", "--set", "warmup_ratio=0",
                                   "--set", "max_steps=6", "--set", "save_steps=1"])
    assert res.exit_code == 1, res.output
    assert "error: training diverged at step 1: weight " in res.output and "Traceback" not in res.output
    assert "no checkpoint was written before it" in res.output
    assert not (out / "merged").exists() and not (out / "summary.json").exists()


class _Blowup(TrainerCallback):
    """From step ``at`` on, every optimizer step runs at an absurd learning rate."""

    def __init__(self, at: int) -> None:
        self.at = at

    def on_step_begin(self, args, state, control, optimizer=None, **kwargs):
        if state.global_step + 1 >= self.at:
            for group in optimizer.param_groups:
                group["lr"] = 1e300


def test_divergence_mid_run_keeps_the_finite_checkpoints_before_it(tmp_path: Path, tiny: Path, toy: Path) -> None:
    from safetensors.torch import load_file

    from compassnav.train.guards import TrainingDiverged
    from compassnav.train.sft import build_sft_trainer

    cfg = load_config(SFTConfig, None, [*FAST, "max_steps=6", "save_steps=1", "logging_steps=1", "merge=false"])
    trainer, _ = build_sft_trainer(cfg, toy, tiny, tmp_path / "run")
    trainer.add_callback(_Blowup(3))
    with pytest.raises(TrainingDiverged, match=r"at step 3: .*checkpoint-2 "):
        trainer.train()
    kept = sorted((tmp_path / "run" / "checkpoints").glob("checkpoint-*"))
    assert [p.name for p in kept] == ["checkpoint-1", "checkpoint-2"]
    for ckpt in kept:
        assert all(bool(t.isfinite().all()) for t in load_file(str(ckpt / "model.safetensors")).values())


def test_a_resume_beside_a_running_run_is_refused(tmp_path: Path, tiny: Path, toy: Path) -> None:
    """Without a lock, ``--resume`` beside a running run interleaved metrics lines and
    overwrote ``merged/`` with the other run's."""
    import os
    import subprocess
    import sys
    import time

    from typer.testing import CliRunner

    from compassnav.cli.main import app

    out = tmp_path / "run"
    sets = [s for item in FAST for s in ("--set", item)] + ["--set", "max_steps=100000", "--set", "save_steps=5"]
    args = ["train", "sft", "--data", str(toy), "--model", str(tiny), "--out", str(out), *sets]
    src = Path(__file__).resolve().parents[1] / "src"
    proc = subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", *args], env={**os.environ, "PYTHONPATH": str(src)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not any((out / "checkpoints").glob("checkpoint-*")):
            assert proc.poll() is None and time.monotonic() < deadline, "the first run did not start training"
            time.sleep(0.2)
        res = CliRunner().invoke(app, [*args, "--resume"])
        assert res.exit_code == 2, res.output
        assert f"is in use by pid {proc.pid}" in res.output and "Traceback" not in res.output
    finally:
        proc.kill()
        proc.wait(timeout=30)
