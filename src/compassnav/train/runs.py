"""Run directories shared by SFT and RFT: config snapshot, checkpoints, resume, summary."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import yaml

from compassnav.train.config import RunSettings

CHECKPOINTS = "checkpoints"
CONFIG_FILE = "config.yaml"
SUMMARY = "summary.json"
_CKPT = re.compile(r"^checkpoint-(\d+)$")


class RunDirError(ValueError):
    """An output directory holds another run, or ``--resume`` has nothing to resume."""


def checkpoints(out: Path) -> list[Path]:
    root = Path(out) / CHECKPOINTS
    if not root.is_dir():
        return []
    found = [p for p in root.iterdir() if p.is_dir() and _CKPT.match(p.name)]
    return sorted(found, key=lambda p: int(_CKPT.match(p.name).group(1)))  # type: ignore[union-attr]


def checkpoint_to_resume(out: Path) -> str | None:
    """The newest complete checkpoint (``trainer_state.json`` written last), or None."""
    done = [p for p in checkpoints(out) if (p / "trainer_state.json").is_file()]
    return str(done[-1]) if done else None


def prepare_run(out: Path, cfg: RunSettings, resume: bool) -> None:
    """Create ``out``; refuse to mix runs: a used directory needs ``--resume`` with the
    same config, and ``--resume`` needs a directory holding this run."""
    out = Path(out)
    snapshot = cfg.model_dump(mode="json")
    cfg_path = out / CONFIG_FILE
    if resume:
        if not cfg_path.is_file():
            raise RunDirError(f"--resume: {str(out)!r} holds no run to resume (no {CONFIG_FILE})")
        old = yaml.safe_load(cfg_path.read_text()) or {}
        keys = sorted(k for k in set(old) | set(snapshot) if k != "max_steps" and old.get(k) != snapshot.get(k))
        if keys:
            raise RunDirError(f"--resume: the config differs from the run's in {', '.join(keys)}")
    elif out.exists() and any(out.iterdir()):
        raise RunDirError(f"{str(out)!r} is not empty: pass --resume to continue that run, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    cfg_path.write_text(yaml.safe_dump(snapshot, sort_keys=False))


def with_exact_resume(trainer_cls: type) -> type:
    """``trainer_cls`` whose resume loads a full fine-tune's checkpoint weights exactly.

    transformers writes a checkpoint in the model's original (hub) layout (Qwen2.5-VL:
    ``model.layers.*``) but ``Trainer._load_from_checkpoint`` reads it back with a plain,
    non-strict ``load_state_dict`` on the model's own names (``model.language_model.layers.*``):
    every key missed, a warning was printed, and the resumed run silently went on from the
    base weights. Here the checkpoint is read with ``from_pretrained`` (which converts the
    layout) and copied in strictly. PEFT checkpoints (adapters) keep transformers' own path.
    """
    cached = _EXACT_RESUME.get(trainer_cls)
    if cached is not None:
        return cached

    def _load_from_checkpoint(self, resume_from_checkpoint: str, model=None) -> None:
        target = self.model if model is None else model
        if hasattr(target, "peft_config"):
            return trainer_cls._load_from_checkpoint(self, resume_from_checkpoint, model)
        model_cls = type(self.accelerator.unwrap_model(target))
        saved = model_cls.from_pretrained(resume_from_checkpoint, dtype=target.dtype)
        target.load_state_dict(saved.state_dict(), strict=True)
        return None

    cls = type(trainer_cls.__name__, (trainer_cls,), {
        "_load_from_checkpoint": _load_from_checkpoint, "__doc__": trainer_cls.__doc__})
    _EXACT_RESUME[trainer_cls] = cls
    return cls


_EXACT_RESUME: dict[type, type] = {}


def use_cpu_threads(threads: int | None) -> None:
    """On a CPU-only machine, run torch with ``threads`` intra-op threads (None: leave it)."""
    import torch

    if threads is not None and not torch.cuda.is_available():
        torch.set_num_threads(threads)


def common_args(cfg: RunSettings, out: Path) -> dict[str, Any]:
    """TrainingArguments both stages share (TRL config classes subclass them)."""
    return dict(
        output_dir=str(Path(out) / CHECKPOINTS),
        seed=cfg.seed,
        data_seed=cfg.seed,
        max_steps=cfg.max_steps,
        logging_steps=cfg.logging_steps,
        save_strategy="steps",
        save_steps=cfg.save_steps,
        save_total_limit=cfg.save_total_limit,
        report_to="none",
        disable_tqdm=not cfg.progress_bar,
        dataloader_num_workers=cfg.dataloader_num_workers,
        bf16=cfg.bf16,
        remove_unused_columns=False,
    )


class NoTrainingStepsError(RuntimeError):
    """A run ended without a single optimizer step: never reported as a trained model."""


def write_summary(out: Path, stage: str, trainer, result, files: dict[str, str],
                  extra: dict[str, Any] | None = None) -> dict[str, Any]:
    if trainer.state.global_step == 0:
        raise NoTrainingStepsError(
            f"{stage} in {out} made 0 optimizer steps (the data is smaller than one step's batch, or "
            "max_steps / epochs allow none): nothing was trained")
    summary = {
        "stage": stage,
        "global_step": trainer.state.global_step,
        "train_runtime_s": result.metrics.get("train_runtime"),
        "train_loss": result.metrics.get("train_loss"),
        "metrics": str(Path(out) / "metrics.jsonl"),
        **files,
        **(extra or {}),
    }
    (Path(out) / SUMMARY).write_text(json.dumps(summary, indent=2))
    return summary


def train_and_save(trainer, processor, out: Path, stage: str, *, resume: bool, lora: bool,
                   merge: bool, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run ``trainer`` (from the last checkpoint with ``resume``), save the LoRA adapter
    (``OUT/adapter``) and, with ``merge`` or a full fine-tune, the merged checkpoint
    (``OUT/merged``); returns the run's summary. Shared by SFT and RFT."""
    from compassnav.train.models import merge_adapter

    result = trainer.train(resume_from_checkpoint=checkpoint_to_resume(out) if resume else None)
    files: dict[str, str] = {}
    if lora:
        trainer.save_model(str(out / "adapter"))
        files["adapter"] = str(out / "adapter")
    if merge or not lora:
        files["merged"] = str(merge_adapter(trainer.model, processor, out / "merged"))
    return write_summary(out, stage, trainer, result, files, extra)
