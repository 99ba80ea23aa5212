"""Typed configuration of the learning study (``compassnav study run``) and its presets.

The study is the CPU-scale counterpart of the paper's training ablations (§5.3,
``tab:ablation_sft`` and ``tab:ablation_reward``): the same rows, trained from scratch on
a small offline Qwen2.5-VL instead of fine-tuning Qwen2.5-VL-7B on 8 GPUs. Everything
the paper fixes keeps its value (reward, prompts, action space, metrics); what had to
shrink to run on two cores (model size, steps, learning rates, episodes) is a named field
here, and the two presets say what they trade:

* ``quick`` runs the whole study in a few minutes (``make demo``, one slow test): every
  table is written, the figures mean nothing;
* ``full`` is the real study (its measured wall time is in ``docs/study.md``).

Pure pydantic: the CLI validates a study config before the training stack is imported.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from compassnav.config import ConfigError, StrictModel, load_config
from compassnav.reward.config import RewardKind

RowName = Literal["base", "sft", "rft-scratch", "rft-sft"]
"""The trained rows of ``tab:ablation_sft``: the untrained model, SFT action-only, RFT from
the untrained model, RFT from SFT. ``rft-sft`` is run once per reward of
:attr:`StudyConfig.rewards` (``tab:ablation_reward``)."""
OfflineHeuristic = Literal["random", "forward", "first", "longest"]
OnlineHeuristic = Literal["oracle", "random", "forward", "first", "longest"]
StopKind = Literal["learned", "oracle"]
PAPER_RFT_REWARD: RewardKind = "gap_aware"
"""The reward of the paper's RFT rows (§4.2); the reward ablation varies it."""


class StudyData(StrictModel):
    """The study's datasets: a training set from train houses, a held-out set from val houses
    (no house in common: the held-out figures are on scenes the models never saw)."""

    train_episodes: int = Field(250, ge=1, description="ObjectNav episodes of the training set (train split)")
    train_seed: int = Field(1, ge=0, description="episode seed of the training set")
    heldout_episodes: int = Field(40, ge=1, description="ObjectNav episodes of the held-out decisions (val split)")
    heldout_seed: int = Field(9137, ge=0, description="episode seed of the held-out set (benchmarks' heuristic rows)")
    heldout_episodes_per_scene: int = Field(4, ge=1, description="held-out episodes per val house")
    res_factor: int = Field(8, ge=1, description="frames: the authors' 1920x1080 view divided by this (240x135 at 8)")
    workers: int = Field(1, ge=1, description="worker processes of data generation")


class StudyModel(StrictModel):
    """The model every trained row starts from: an offline Qwen2.5-VL built from a config
    (``compassnav train tiny-model --preset``), one per study seed."""

    preset: Literal["tiny", "small"] = Field("tiny", description="model size (compassnav.train.presets)")
    checkpoint: str | None = Field(
        None, description="a local pretrained Qwen2.5-VL directory (e.g. Qwen2.5-VL-3B-Instruct, downloaded by "
        "you) that every seed starts from instead of a model built from a config; preset is then unused. "
        "With a pretrained model set sft.lora / rft.lora and the paper's learning rates")


class StudySFT(StrictModel):
    """SFT action-only (the paper's SFT target is the teacher's reasoning; without a
    teacher endpoint the study trains the oracle's bare answers), full fine-tune, with the
    Stop Agent's answers in the same model."""

    max_steps: int = Field(150, ge=1, description="150 x 8 = 1,200 rows: about half an epoch of the full training set")
    learning_rate: float = Field(5e-3, gt=0.0, description="a model trained from scratch needs far more than the paper's 2e-4 (LoRA on a 7B)")
    batch_size: int = Field(8, ge=1)
    warmup_ratio: float = Field(0.03, ge=0.0, le=1.0, description="the paper's warmup")
    stop: Literal["include", "exclude"] = Field("include", description="train the Stop Agent's answers too")
    lora: bool = Field(False, description="false: full fine-tune (a model built from a config has nothing to "
                       "keep); true: the paper's LoRA (compassnav.train.config's adapter defaults)")


class StudyRFT(StrictModel):
    """GRPO with the paper's group size and KL, full fine-tune, on the training set."""

    max_steps: int = Field(40, ge=1)
    learning_rate: float = Field(5e-4, gt=0.0, description="the paper's 1e-6 is for a pretrained 7B")
    prompts_per_step: int = Field(4, ge=1, description="global batch in prompts (the paper: 128)")
    num_generations: int = Field(5, ge=2, description="GRPO group size (the paper: 5)")
    beta: float = Field(1e-2, ge=0.0, description="KL coefficient (the paper: 1e-2)")
    temperature: float = Field(1.0, gt=0.0, description="sampling temperature of the rollouts (the paper: 1.0)")
    max_completion_length: int = Field(12, ge=1, description="action-only answers: <answer>k</answer> fits in 12 tokens")
    lora: bool = Field(False, description="as sft.lora, for GRPO")


class StudyCurves(StrictModel):
    """Held-out top-1 against step: each training run keeps ``points`` checkpoints and each
    is scored greedily on the first ``samples`` held-out decisions."""

    points: int = Field(3, ge=1, description="checkpoints per run scored for the curve")
    samples: int = Field(48, ge=1, description="held-out decisions scored per checkpoint")


class StudyOnline(StrictModel):
    """Closed-loop evaluation (``eval run``) of every row on val episodes, with each seed's
    learned Stop Agent (its SFT model) and with the oracle stop. Heuristic rows run once
    per training seed too, on that seed's episodes."""

    episodes: int = Field(17, ge=1, description="val episodes per training seed: 3 seeds x 17 = 51 episodes per row")
    seed: int = Field(0, ge=0, description="episode sampling seed of the first training seed; the i-th seed's "
                      "episodes use seed + i, so a row's seeds see different episodes and every row of one seed "
                      "the same ones (paired)")
    max_decisions: int = Field(
        30, ge=1, description="decisions per episode at most (the paper's budget, 500 primitive steps, also holds): "
        "an invalid answer moves one primitive step, so a model that never answers validly would take 500 model "
        "calls per episode; the oracle needs about 5 decisions per trajectory")
    stops: list[StopKind] = Field(["learned", "oracle"], min_length=1)
    heuristics: list[OnlineHeuristic] = Field(["oracle", "random", "forward"])


class StudyConfig(StrictModel):
    """One study: datasets, model, rows, seeds, evaluation. A study directory holds one
    config; resuming it with another refuses, naming the keys that differ."""

    seeds: list[int] = Field([0, 1, 2], min_length=1, description="training seeds of every trained row")
    rows: list[RowName] = Field(["base", "sft", "rft-scratch", "rft-sft"], min_length=1)
    rewards: list[RewardKind] = Field(
        ["gap_aware", "binary", "minmax"], min_length=1,
        description="rft-sft once per reward (tab:ablation_reward); the first is also rft-scratch's")
    bonus: list[float] = Field([], description="extra rft-sft rows with the gap-aware reward's B (tab:ablation_studies)")
    temperatures: list[float] = Field([], description="extra rft-sft rows with the gap-aware reward's T")
    offline_heuristics: list[OfflineHeuristic] = Field(["random", "forward", "first", "longest"])
    answer_tokens: int = Field(12, ge=1, description="greedy answer budget of every evaluation (action-only answers)")
    data: StudyData = StudyData()
    model: StudyModel = StudyModel()
    sft: StudySFT = StudySFT()
    rft: StudyRFT = StudyRFT()
    curves: StudyCurves = StudyCurves()
    online: StudyOnline = StudyOnline()

    @model_validator(mode="after")
    def _distinct(self) -> StudyConfig:
        for name in ("seeds", "rows", "rewards", "bonus", "temperatures"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                raise ValueError(f"{name} lists a value twice: {values}")
        if "rft-sft" in self.rows and "sft" not in self.rows:
            raise ValueError("rows: rft-sft starts from sft; add sft to rows")
        return self


QUICK = {
    "seeds": [0, 1],
    "data": {"train_episodes": 8, "heldout_episodes": 4, "heldout_episodes_per_scene": 2},
    "sft": {"max_steps": 12},
    "rft": {"max_steps": 2, "prompts_per_step": 2},
    "curves": {"points": 2, "samples": 8},
    "online": {"episodes": 2, "max_decisions": 15, "heuristics": ["oracle", "forward"]},
    "offline_heuristics": ["random", "first"],
}
"""Every table in a few minutes on two cores: two seeds (the fewest that give a spread),
tiny sets, a handful of steps. Its figures check the plumbing, not the science."""

PRESETS: dict[str, dict[str, Any]] = {"quick": QUICK, "full": {}}
"""``full`` is the defaults of :class:`StudyConfig`."""


def preset_config(name: str, path: str | Path | None = None, overrides: list[str] | None = None) -> StudyConfig:
    """The preset ``name``, a YAML file over it, then ``--set`` style ``overrides``."""
    if name not in PRESETS:
        raise ConfigError(f"unknown study preset {name!r}; expected one of {', '.join(PRESETS)}")
    return load_config(StudyConfig, path, overrides, base=PRESETS[name])
