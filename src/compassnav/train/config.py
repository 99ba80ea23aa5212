"""Typed configuration of the training recipe (paper Appendix "Training Configurations").

Defaults are the paper's values: SFT with LoRA r64 / alpha 128 / dropout 0.05 on the
language model's projections, lr 2e-4 cosine, warmup 0.03, 3 epochs, cutoff 4,096;
RFT with GRPO, 5 generations, KL 1e-2 against the frozen SFT policy, temperature 1.0,
top-p 0.99, lr 1e-6, weight decay 1e-2, global batch 128. Pure pydantic: importing this
module loads no torch, so the CLI validates a config before the heavy stack starts.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from compassnav.config import StrictModel
from compassnav.prompts.answers import MAX_RESPONSE_TOKENS
from compassnav.reward.config import RewardConfig

LM_PROJECTIONS = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj")
"""The paper's LoRA targets (Appendix: all attention and feed-forward projections)."""

DEFAULT_LORA_TARGET = r".*language_model.*\.(q_proj|k_proj|v_proj|o_proj|gate_proj|up_proj|down_proj)$"
"""A regex (PEFT ``target_modules`` as a string is a full-match regex) on the language
model only: the vision tower's MLP also has gate/up/down projections and must stay out."""

VISION_MARKERS = ("visual", "vision")
"""Module-name parts of the vision tower in Qwen2.5-VL (``model.visual.blocks...``)."""

Target = Literal["full", "action-only"]


class LoraSettings(StrictModel):
    """PEFT LoRA; ``enabled: false`` means a full fine-tune."""

    enabled: bool = True
    r: int = Field(64, ge=1)
    alpha: int = Field(128, ge=1)
    dropout: float = Field(0.05, ge=0.0, lt=1.0)
    target_modules: str | list[str] = DEFAULT_LORA_TARGET

    @field_validator("target_modules")
    @classmethod
    def _regex_compiles(cls, v: str | list[str]) -> str | list[str]:
        if isinstance(v, str):
            try:
                re.compile(v)
            except re.error as exc:
                raise ValueError(f"target_modules is not a valid regex: {exc}") from exc
        elif not v:
            raise ValueError("target_modules must name at least one module")
        return v


class RunSettings(StrictModel):
    """What every run shares: steps, logging, checkpoints, seed."""

    seed: int = 0
    max_steps: int = Field(-1, description="-1: train for num_train_epochs")
    logging_steps: int = Field(1, ge=1)
    save_steps: int = Field(50, ge=1, description="checkpoint every N optimizer steps")
    save_total_limit: int | None = Field(3, ge=1)
    progress_bar: bool = True
    dataloader_num_workers: int = Field(0, ge=0)
    max_samples: int | None = Field(None, ge=1, description="use only the first N samples")
    max_pixels: int | None = Field(
        None, ge=1, description="image resolution cap for the processor (None: the model's own)"
    )
    bf16: bool = False
    cpu_threads: int | None = Field(
        1, ge=1, description="torch threads when training on CPU (small models run fastest on one; "
        "two threads on two busy cores were 14-20x slower); null: torch's default",
    )


class SFTConfig(RunSettings):
    """Stage 1: supervised fine-tuning on teacher traces (or the oracle's bare answers)."""

    target: Target = Field(
        "full",
        description="full: the teacher's <think>...</think><answer>k</answer>; action-only: "
        "<answer>k</answer> (an RFT set's optimal answers work, so no teacher is needed)",
    )
    stop: Literal["include", "exclude"] = Field(
        "include",
        description="include: also train the Stop Agent's answers on the set's stop samples (one model "
        "navigates and stops, used as --stop local:DIR); exclude: navigation rows only",
    )
    lora: LoraSettings = LoraSettings()
    learning_rate: float = Field(2e-4, gt=0.0)
    lr_scheduler_type: str = "cosine"
    warmup_ratio: float = Field(0.03, ge=0.0, le=1.0)
    weight_decay: float = Field(0.01, ge=0.0)
    num_train_epochs: float = Field(3.0, gt=0.0)
    per_device_train_batch_size: int = Field(8, ge=1)
    gradient_accumulation_steps: int = Field(2, ge=1)
    max_length: int = Field(4096, ge=16, description="cutoff_len in tokens")
    gradient_checkpointing: bool = False
    merge: bool = Field(True, description="merge the adapter into OUT/merged at the end")


class RFTConfig(RunSettings):
    """Stage 2: GRPO with the gap-aware hybrid reward (0.9 x accuracy + 0.1 x format)."""

    reward: RewardConfig = RewardConfig()
    lora: LoraSettings = LoraSettings()
    num_generations: int = Field(5, ge=2)
    beta: float = Field(1e-2, ge=0.0, description="KL coefficient against the frozen SFT policy")
    temperature: float = Field(1.0, gt=0.0)
    top_p: float = Field(0.99, gt=0.0, le=1.0)
    learning_rate: float = Field(1e-6, gt=0.0)
    weight_decay: float = Field(1e-2, ge=0.0)
    lr_scheduler_type: str = "constant"
    warmup_ratio: float = Field(0.0, ge=0.0, le=1.0)
    num_train_epochs: float = Field(15.0, gt=0.0)
    global_batch_size: int = Field(
        128, ge=1, description="prompts per optimizer step (EasyR1's actor.global_batch_size)"
    )
    per_device_train_batch_size: int = Field(
        4, ge=1, description="completions per micro-batch (the paper's micro-batch 4)"
    )
    max_completion_length: int = Field(MAX_RESPONSE_TOKENS, ge=1)  # paper Appendix: max response 2,024
    loss_type: str = "grpo"

    @model_validator(mode="after")
    def _batches_divide(self) -> RFTConfig:
        if self.completions_per_step % self.per_device_train_batch_size:
            raise ValueError(
                f"global_batch_size x num_generations = {self.completions_per_step} completions must be "
                f"a multiple of per_device_train_batch_size {self.per_device_train_batch_size}"
            )
        return self

    @property
    def completions_per_step(self) -> int:
        return self.global_batch_size * self.num_generations

    @property
    def gradient_accumulation_steps(self) -> int:
        """On one process: completions per step = micro-batch x accumulation."""
        return self.completions_per_step // self.per_device_train_batch_size


class ExportSettings(StrictModel):
    """What ``train export-config`` needs beyond the recipe: where the models are, the
    cluster, and the frameworks' own limits (the authors' EasyR1 config). The recipe itself
    (LoRA, batches, epochs, the response budget, the reward) is read from ``sft`` and
    ``rft``, the same configs ``train sft`` / ``train rft`` take, never repeated here."""

    model_path: str = "Qwen/Qwen2.5-VL-7B-Instruct"
    sft_model_path: str = "saves/compassnav-sft/merged"
    n_gpus_per_node: int = Field(8, ge=1, description="GPUs per node (the paper: 8; SFT's batch 8 GPUs x 8 x 2 = 128)")
    nnodes: int = Field(1, ge=1)
    max_prompt_length: int = Field(7000, ge=1, description="EasyR1 data.max_prompt_length (the authors' EasyR1 fork: 7,000 tokens)")
    max_pixels: int = Field(5_000_000, ge=1, description="image resolution cap (the authors' EasyR1 fork: 5,000,000)")
    rollout_batch_size: int = Field(512, ge=1, description="EasyR1 data.rollout_batch_size (EasyR1's default at the authors' time: 512)")
    experiment_name: str = "compassnav_grpo"
    sft: SFTConfig = SFTConfig()
    rft: RFTConfig = RFTConfig()

    @field_validator("rft")
    @classmethod
    def _whole_epochs(cls, v: RFTConfig) -> RFTConfig:
        if not float(v.num_train_epochs).is_integer():
            raise ValueError(f"EasyR1 counts whole epochs; rft.num_train_epochs is {v.num_train_epochs}")
        return v


def matches_vision_tower(name: str) -> bool:
    """Whether a module name lies in the vision tower (``model.visual.blocks.0.mlp...``)."""
    return any(marker in name for marker in VISION_MARKERS)
