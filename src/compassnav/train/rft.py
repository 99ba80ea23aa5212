"""Stage 2, RFT: TRL ``GRPOTrainer`` with the gap-aware hybrid reward (paper §4.3, Appendix).

The reward is the project's TRL adapter (:mod:`compassnav.reward.adapters.trl`) twice:
its accuracy part (gap-aware / binary / min-max, from ``reward.kind``) and its format
part, weighted ``reward.w_acc`` / ``reward.w_fmt`` (0.9 / 0.1) by TRL, so the total is
the adapter's ``overall`` score and each component is logged with its mean and std.
The candidates' distances reach the reward from the dataset's ``distances`` column.

KL (``beta``, 1e-2) is taken against the model the run starts from: with LoRA (default)
a fresh adapter goes on top of the merged SFT checkpoint and the reference is the same
model with the adapter off, i.e. the frozen SFT policy; with ``lora.enabled: false`` it
is a full fine-tune and TRL keeps a frozen copy as the reference.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from compassnav.data.lock import exclusive
from compassnav.reward.adapters.trl import make_trl_reward_func
from compassnav.train.config import RFTConfig
from compassnav.train.datasets import TrainDataError, rft_dataset
from compassnav.train.heldout import record_training_data
from compassnav.train.models import check_model_dir, load_model, peft_config
from compassnav.train.runs import (
    common_args,
    prepare_run,
    train_and_save,
    use_cpu_threads,
    with_exact_resume,
)


def reward_functions(cfg: RFTConfig) -> tuple[list[Any], list[float]]:
    """``(reward_funcs, reward_weights)`` for ``GRPOTrainer``: accuracy and format."""
    funcs = [
        make_trl_reward_func(cfg.reward, distances_column="distances", component="accuracy"),
        make_trl_reward_func(cfg.reward, distances_column="distances", component="format"),
    ]
    return funcs, [cfg.reward.w_acc, cfg.reward.w_fmt]


def build_rft_trainer(cfg: RFTConfig, data: Path, model_dir: Path, out: Path, *, resume: bool = False,
                      reward_funcs: list[Any] | None = None):
    """Validate everything, then return ``(trainer, processor)`` ready to ``train()``.

    ``reward_funcs`` replaces the accuracy/format pair (tests wrap them to watch calls).
    """
    from trl import GRPOConfig, GRPOTrainer

    from compassnav.train.guards import FiniteGuard
    from compassnav.train.metrics import MetricsCallback

    check_model_dir(model_dir)
    dataset = rft_dataset(data, cfg.max_samples)  # refuses a set without distances
    if len(dataset) < cfg.global_batch_size:  # else TRL finishes "successfully" after 0 optimizer steps
        raise TrainDataError(
            f"{data}: {len(dataset)} prompts, fewer than one optimizer step's global_batch_size "
            f"({cfg.global_batch_size}): generate more data or lower --set global_batch_size")
    prepare_run(out, cfg, resume)
    use_cpu_threads(cfg.cpu_threads)
    model, processor = load_model(model_dir, cfg.max_pixels)
    lora = peft_config(model, cfg.lora) if cfg.lora.enabled else None
    funcs, weights = reward_functions(cfg)
    if reward_funcs is not None:
        funcs, weights = reward_funcs, [1.0] * len(reward_funcs)
    args = GRPOConfig(
        **common_args(cfg, out),
        learning_rate=cfg.learning_rate,
        weight_decay=cfg.weight_decay,
        lr_scheduler_type=cfg.lr_scheduler_type,
        warmup_steps=cfg.warmup_ratio,
        num_train_epochs=cfg.num_train_epochs,
        per_device_train_batch_size=cfg.per_device_train_batch_size,
        gradient_accumulation_steps=cfg.gradient_accumulation_steps,
        num_generations=cfg.num_generations,
        beta=cfg.beta,
        temperature=cfg.temperature,
        top_p=cfg.top_p,
        max_completion_length=cfg.max_completion_length,
        loss_type=cfg.loss_type,
        reward_weights=weights,
        log_completions=False,
    )
    trainer = with_exact_resume(GRPOTrainer)(
        model=model,
        reward_funcs=funcs,
        args=args,
        train_dataset=dataset,
        processing_class=processor,
        peft_config=lora,
        callbacks=[MetricsCallback(out), FiniteGuard()],
    )
    return trainer, processor


def run_rft(cfg: RFTConfig, data: Path, model_dir: Path, out: Path, *, resume: bool = False,
            merge: bool = True) -> dict[str, Any]:
    """Train; save the adapter (LoRA) and the merged policy ``OUT/merged``; a summary."""
    out = Path(out)
    with exclusive(out, "training run"):  # a --resume beside a running run is refused
        trainer, processor = build_rft_trainer(cfg, data, model_dir, out, resume=resume)
        summary = train_and_save(trainer, processor, out, "rft", resume=resume, lora=cfg.lora.enabled, merge=merge)
        record_training_data(out, "rft", data, cfg.max_samples, model_dir)  # what held-out means for it
        return summary
