"""``train control``: prove a checkpoint can learn what only its image says, on the real path.

Two checks, both through :func:`compassnav.train.sft.run_sft` (TRL ``SFTTrainer``, the
completion-only loss, the model's own processor) and read back with
:mod:`compassnav.train.probes` and :func:`compassnav.train.evaluate.evaluate_models`:

1. **overfit**: one batch of control samples, trained on alone at a constant learning
   rate, must reach ~zero loss on the answer token. Only the image tells the samples
   apart, so a pipeline that drops, blanks or cannot route the image fails here in a
   minute.
2. **held-out**: SFT on ``train_samples`` control images, scored on ``heldout_samples``
   new ones (other seeds): accuracy far above ``1 / positions`` says the image is read.

Layout of ``OUT``: ``data/{train,heldout}`` (Compass-Data-RFT sets, reused when they
exist), ``overfit/`` and ``sft/`` (run directories), ``control.json`` (the result).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.train.config import LoraSettings, SFTConfig, Target
from compassnav.train.control import (
    HELDOUT_SEED_OFFSET,
    TRAIN_SEED_OFFSET,
    ControlData,
    write_control_set,
)

RESULT = "control.json"


class ControlSFT(SFTConfig):
    """SFT for the control: a full fine-tune from scratch, so far above the paper's lr."""

    target: Target = "action-only"
    lora: LoraSettings = LoraSettings(enabled=False)
    learning_rate: float = Field(5e-3, gt=0.0)
    per_device_train_batch_size: int = Field(8, ge=1)
    gradient_accumulation_steps: int = Field(1, ge=1)
    max_steps: int = Field(600, description="-1: train for num_train_epochs")
    save_steps: int = Field(100_000, ge=1)
    progress_bar: bool = False


class ControlConfig(StrictModel):
    data: ControlData = ControlData()
    train_samples: int = Field(512, ge=1)
    heldout_samples: int = Field(128, ge=1)
    seed: int = 0
    sft: ControlSFT = ControlSFT()
    overfit_samples: int = Field(8, ge=1, description="the one batch of the overfit check")
    overfit_steps: int = Field(100, ge=0, description="0: skip the overfit check")
    overfit_learning_rate: float = Field(5e-3, gt=0.0)
    probe_samples: int = Field(32, ge=1, description="held-out samples for the black-image probe")


@dataclass(frozen=True)
class OverfitResult:
    samples: int
    steps: int
    answer_loss_before: float
    answer_loss_after: float
    accuracy_after: float
    wall_s: float


@dataclass(frozen=True)
class ControlResult:
    chance: float
    heldout_accuracy: float  # greedy generation, scored like train evaluate (top-1 agreement)
    heldout_invalid_rate: float
    heldout_answer_loss: float
    train_accuracy: float  # argmax of the answer digit on the first heldout_samples train samples
    black_image_max_change: float
    black_image_argmax_changed: float
    steps: int
    train_wall_s: float
    train_samples_per_s: float
    overfit: OverfitResult | None


def control_sets(cfg: ControlConfig, out: Path) -> tuple[Path, Path]:
    """The train and held-out sets under ``out/data``: written once, then reused only
    when they were written with the same images, size and seed (else refused)."""
    from compassnav.data.writer import read_manifest

    data = Path(out) / "data"
    sets = []
    for name, n, offset in (("train", cfg.train_samples, TRAIN_SEED_OFFSET),
                            ("heldout", cfg.heldout_samples, HELDOUT_SEED_OFFSET)):
        path = data / name
        want = {"config": {"control": cfg.data.model_dump(mode="json")}, "seed": cfg.seed + offset, "num_units": n}
        if (path / "manifest.json").is_file():
            have = read_manifest(path)
            diff = sorted(k for k, v in want.items() if have.get(k) != v)
            if diff or have.get("status") != "complete":
                raise ValueError(f"{str(path)!r} holds another control set ({', '.join(diff) or 'incomplete'} "
                                 "differ): use another --out")
        else:
            write_control_set(path, n, cfg.seed + offset, cfg.data)
        sets.append(path)
    return sets[0], sets[1]


def overfit_one_batch(cfg: ControlConfig, train: Path, model_dir: Path, out: Path) -> OverfitResult:
    """Train on the first ``overfit_samples`` alone (one batch, constant lr), then read
    the answer-token loss on exactly those samples, before and after."""
    from compassnav.models.checkpoint import load_model
    from compassnav.train.datasets import rft_rows
    from compassnav.train.probes import answer_accuracy, answer_token_loss
    from compassnav.train.sft import run_sft

    n = cfg.overfit_samples
    sft = cfg.sft.model_copy(update=dict(
        max_samples=n, per_device_train_batch_size=n, gradient_accumulation_steps=1, max_steps=cfg.overfit_steps,
        learning_rate=cfg.overfit_learning_rate, lr_scheduler_type="constant", warmup_ratio=0.0, weight_decay=0.0))
    rows = rft_rows(train, n)
    model, processor = load_model(model_dir, sft.max_pixels)
    before = answer_token_loss(model, processor, rows)
    t0 = time.perf_counter()
    summary = run_sft(sft, train, model_dir, out)
    wall = time.perf_counter() - t0
    model, processor = load_model(Path(summary["merged"]), sft.max_pixels)
    return OverfitResult(n, summary["global_step"], before, answer_token_loss(model, processor, rows),
                         answer_accuracy(model, processor, rows), wall)


def run_control(cfg: ControlConfig, model_dir: Path, out: Path) -> ControlResult:
    """Both checks; writes ``out/control.json`` and returns the result."""
    from compassnav.models.checkpoint import check_model_dir, load_model
    from compassnav.models.generation import GenerationConfig
    from compassnav.train.datasets import rft_rows
    from compassnav.train.evaluate import evaluate_models
    from compassnav.train.probes import answer_accuracy, answer_token_loss, image_sensitivity
    from compassnav.train.sft import run_sft

    check_model_dir(model_dir)
    out = Path(out)
    train, heldout = control_sets(cfg, out)
    overfit = overfit_one_batch(cfg, train, model_dir, out / "overfit") if cfg.overfit_steps else None
    summary = run_sft(cfg.sft, train, model_dir, out / "sft")
    wall = float(summary["train_runtime_s"])
    merged = Path(summary["merged"])
    ev = evaluate_models({"control": merged}, heldout, generation=GenerationConfig(max_new_tokens=8),
                         max_pixels=cfg.sft.max_pixels, cpu_threads=cfg.sft.cpu_threads)["control"]
    model, processor = load_model(merged, cfg.sft.max_pixels)
    held = rft_rows(heldout)
    sens = image_sensitivity(model, processor, held[: cfg.probe_samples])
    steps = summary["global_step"]
    result = ControlResult(
        chance=1.0 / cfg.data.positions,
        heldout_accuracy=ev["top1_agreement"],
        heldout_invalid_rate=ev["invalid_rate"],
        heldout_answer_loss=answer_token_loss(model, processor, held),
        train_accuracy=answer_accuracy(model, processor, rft_rows(train, cfg.heldout_samples)),
        black_image_max_change=sens.max_abs_change,
        black_image_argmax_changed=sens.argmax_changed,
        steps=steps,
        train_wall_s=wall,
        train_samples_per_s=steps * cfg.sft.per_device_train_batch_size * cfg.sft.gradient_accumulation_steps / wall,
        overfit=overfit,
    )
    (out / RESULT).write_text(json.dumps({"config": cfg.model_dump(mode="json"), "result": asdict(result)}, indent=2))
    return result
