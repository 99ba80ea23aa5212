"""Stage 1, SFT: TRL ``SFTTrainer`` + PEFT LoRA on Compass-Data (paper Appendix, SFT).

The loss covers the assistant's completion only (prompt-completion rows, see
:mod:`compassnav.train.datasets`). ``target: action-only`` trains ``<answer>k</answer>``
(the paper's action-only ablation; from an RFT set it is the oracle's optimal id, so no
teacher is needed). Layout of ``OUT``: ``checkpoints/`` (every ``save_steps``, what
``resume`` continues from), ``adapter/`` (LoRA), ``merged/`` (the full checkpoint RFT
starts from), ``metrics.jsonl``, ``config.yaml``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from compassnav.data.lock import exclusive
from compassnav.train.config import SFTConfig
from compassnav.train.datasets import SFTMix, sft_mix, to_dataset
from compassnav.train.heldout import record_training_data
from compassnav.train.models import check_model_dir, load_model, peft_config
from compassnav.train.runs import (
    common_args,
    prepare_run,
    train_and_save,
    use_cpu_threads,
    with_exact_resume,
)


def build_sft_trainer(cfg: SFTConfig, data: Path, model_dir: Path, out: Path, *, resume: bool = False,
                      mix: SFTMix | None = None):
    """Validate everything, then return ``(trainer, processor)`` ready to ``train()``
    (``mix``: the rows, when the caller read them already)."""
    from trl import SFTConfig as TrlSFTConfig
    from trl import SFTTrainer

    from compassnav.train.guards import FiniteGuard
    from compassnav.train.metrics import MetricsCallback

    check_model_dir(model_dir)
    if mix is None:
        mix = sft_mix(data, cfg.target, cfg.max_samples, cfg.stop)  # refuses a set without answers
    dataset = to_dataset(mix.rows)
    prepare_run(out, cfg, resume)
    use_cpu_threads(cfg.cpu_threads)
    model, processor = load_model(model_dir, cfg.max_pixels)
    lora = peft_config(model, cfg.lora) if cfg.lora.enabled else None  # refuses vision targets
    args = TrlSFTConfig(
        **common_args(cfg, out),
        learning_rate=cfg.learning_rate,
        lr_scheduler_type=cfg.lr_scheduler_type,
        warmup_steps=cfg.warmup_ratio,  # a float in [0, 1) is a ratio of the total steps
        weight_decay=cfg.weight_decay,
        num_train_epochs=cfg.num_train_epochs,
        per_device_train_batch_size=cfg.per_device_train_batch_size,
        gradient_accumulation_steps=cfg.gradient_accumulation_steps,
        max_length=cfg.max_length,
        completion_only_loss=True,
        gradient_checkpointing=cfg.gradient_checkpointing,
    )
    trainer = with_exact_resume(SFTTrainer)(
        model=model,
        args=args,
        train_dataset=dataset,
        processing_class=processor,
        peft_config=lora,
        callbacks=[MetricsCallback(out), FiniteGuard()],
    )
    return trainer, processor


def run_sft(cfg: SFTConfig, data: Path, model_dir: Path, out: Path, *, resume: bool = False) -> dict[str, Any]:
    """Train, save the adapter and (``cfg.merge``) the merged checkpoint; returns a summary."""
    out = Path(out)
    with exclusive(out, "training run"):  # a --resume beside a running run is refused
        check_model_dir(model_dir)  # a bad model directory is named before the data is read
        mix = sft_mix(data, cfg.target, cfg.max_samples, cfg.stop)
        trainer, processor = build_sft_trainer(cfg, data, model_dir, out, resume=resume, mix=mix)
        summary = train_and_save(trainer, processor, out, "sft", resume=resume, lora=cfg.lora.enabled,
                                 merge=cfg.merge, extra={"rows": mix.counts()})
        record_training_data(out, "sft", data, cfg.max_samples, model_dir,  # what held-out means for it
                             with_stop=cfg.stop == "include")
        return summary
