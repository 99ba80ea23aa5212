"""``train export-config``: the recipe as configs for the stacks the paper used at scale.

- ``easyr1``: ``easyr1/config.yaml`` for ``python3 -m verl.trainer.main config=...``
  (hiyouga/EasyR1 ``examples/config.yaml`` layout, keys checked against
  ``verl/trainer/config.py`` and ``verl/workers/*/config.py`` at b44b311), the data as
  EasyR1 reads it (``compassnav data export --format easyr1``: ``problem`` / ``images`` /
  ``answer``), a ``nav.jinja`` format template, and our reward adapter's path;
- ``llamafactory``: ``llamafactory/sft.yaml`` for ``llamafactory-cli train`` (LoRA r64 /
  a128 / dropout 0.05, cutoff 4096, 3 epochs, lr 2e-4 cosine, warmup 0.03, DeepSpeed
  ZeRO-2; keys of ``src/llamafactory/hparams`` at ff6d4d1) plus the sharegpt dataset and
  its ``dataset_info.json``;
- both write ``trl/accelerate.yaml`` + ``trl/ds_z2.json``: one node, DeepSpeed ZeRO-2,
  for ``accelerate launch ... -m compassnav.cli.main train sft|rft``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from compassnav.reward.adapters import adapter_path
from compassnav.train.config import LM_PROJECTIONS, ExportSettings

STACKS = ("easyr1", "llamafactory")
FORMAT_TEMPLATE = "{{ content | trim }}\n"
"""EasyR1 renders ``format_prompt`` with ``content`` = the ``problem`` column. Our prompts
already carry the instructions and start with the one ``<image>`` tag (the authors'
``<image> {{ content }}`` layout), so the template passes the prompt through unchanged."""


def ds_zero2() -> dict[str, Any]:
    """DeepSpeed ZeRO-2 with ``auto`` values (the HF integration fills them from the args)."""
    return {
        "train_batch_size": "auto",
        "train_micro_batch_size_per_gpu": "auto",
        "gradient_accumulation_steps": "auto",
        "gradient_clipping": "auto",
        "zero_allow_untested_optimizer": True,
        "bf16": {"enabled": "auto"},
        "zero_optimization": {
            "stage": 2,
            "allgather_partitions": True,
            "allgather_bucket_size": 5e8,
            "overlap_comm": False,
            "reduce_scatter": True,
            "reduce_bucket_size": 5e8,
            "contiguous_gradients": True,
        },
    }


def accelerate_config(num_processes: int, ds_path: str) -> dict[str, Any]:
    return {
        "compute_environment": "LOCAL_MACHINE",
        "distributed_type": "DEEPSPEED",
        "deepspeed_config": {"deepspeed_config_file": ds_path, "zero3_init_flag": False},
        "machine_rank": 0,
        "main_training_function": "main",
        "num_machines": 1,
        "num_processes": num_processes,
        "rdzv_backend": "static",
        "same_network": True,
        "use_cpu": False,
    }


def easyr1_config(s: ExportSettings, data_dir: str, template: str) -> dict[str, Any]:
    rft = s.rft
    r = rft.reward
    return {
        "data": {
            "train_files": data_dir, "val_files": data_dir,
            "prompt_key": "problem", "answer_key": "answer", "image_key": "images",
            "max_prompt_length": s.max_prompt_length, "max_response_length": rft.max_completion_length,
            "rollout_batch_size": s.rollout_batch_size, "val_batch_size": s.rollout_batch_size,
            "format_prompt": template, "shuffle": True, "seed": 1,
            "max_pixels": s.max_pixels, "min_pixels": 3136, "filter_overlong_prompts": True,
        },
        "algorithm": {
            "adv_estimator": "grpo", "disable_kl": False, "use_kl_loss": True,
            "kl_penalty": "low_var_kl", "kl_coef": rft.beta,
        },
        "worker": {
            "actor": {
                "global_batch_size": rft.global_batch_size,
                "micro_batch_size_per_device_for_update": rft.per_device_train_batch_size,
                "micro_batch_size_per_device_for_experience": 16,
                "max_grad_norm": 1.0,
                "padding_free": True,
                "model": {"model_path": s.sft_model_path, "enable_gradient_checkpointing": True,
                          "trust_remote_code": False, "freeze_vision_tower": False},
                "optim": {"lr": rft.learning_rate, "weight_decay": rft.weight_decay, "strategy": "adamw",
                          "lr_warmup_ratio": rft.warmup_ratio},
                "fsdp": {"enable_full_shard": True, "enable_cpu_offload": False},
                "offload": {"offload_params": True, "offload_optimizer": True},
            },
            "rollout": {"n": rft.num_generations, "temperature": rft.temperature, "top_p": rft.top_p,
                        "gpu_memory_utilization": 0.6, "tensor_parallel_size": 2,
                        "val_override_config": {"temperature": 0.5, "n": 1}},
            "ref": {"fsdp": {"enable_full_shard": True, "enable_cpu_offload": True}},
            "reward": {
                "reward_function": adapter_path("easyr1"),
                "reward_function_kwargs": {"kind": r.kind, "tau": r.tau, "beta_max": r.beta_max,
                                           "w_acc": r.w_acc, "w_fmt": r.w_fmt},
            },
        },
        "trainer": {
            "total_epochs": int(rft.num_train_epochs), "max_steps": None, "project_name": "compassnav",
            "experiment_name": s.experiment_name, "logger": ["file"], "nnodes": s.nnodes,
            "n_gpus_per_node": s.n_gpus_per_node, "val_freq": 5, "val_before_train": False,
            "save_freq": 5, "save_limit": 3, "save_checkpoint_path": f"checkpoints/{s.experiment_name}",
            "find_last_checkpoint": True,
        },
    }


def llamafactory_config(s: ExportSettings, dataset_dir: str, ds_path: str) -> dict[str, Any]:
    sft = s.sft
    return {
        "model_name_or_path": s.model_path,
        "image_max_pixels": s.max_pixels,
        "trust_remote_code": True,
        "stage": "sft", "do_train": True, "finetuning_type": "lora",
        "lora_rank": sft.lora.r, "lora_alpha": sft.lora.alpha, "lora_dropout": sft.lora.dropout,
        "lora_target": ",".join(LM_PROJECTIONS),
        "freeze_vision_tower": True,
        "dataset": "compassnav", "dataset_dir": dataset_dir, "template": "qwen2_vl",
        "cutoff_len": sft.max_length, "preprocessing_num_workers": 16,
        "output_dir": "saves/compassnav-sft/lora", "logging_steps": 10, "save_steps": 500,
        "plot_loss": True, "overwrite_output_dir": True, "report_to": "none",
        "per_device_train_batch_size": sft.per_device_train_batch_size,
        "gradient_accumulation_steps": sft.gradient_accumulation_steps,
        "learning_rate": sft.learning_rate, "num_train_epochs": sft.num_train_epochs,
        "lr_scheduler_type": sft.lr_scheduler_type,
        "warmup_steps": sft.warmup_ratio,  # transformers 5: a float < 1 is a ratio (warmup_ratio is gone)
        "weight_decay": sft.weight_decay, "bf16": True, "gradient_checkpointing": True,
        "deepspeed": ds_path, "ddp_timeout": 180000000, "resume_from_checkpoint": None,
    }


def _write_trl(out: Path, s: ExportSettings) -> list[str]:
    (out / "trl").mkdir(parents=True, exist_ok=True)
    ds = out / "trl" / "ds_z2.json"
    ds.write_text(json.dumps(ds_zero2(), indent=2))
    acc = out / "trl" / "accelerate.yaml"
    acc.write_text(yaml.safe_dump(accelerate_config(s.n_gpus_per_node, str(ds.resolve())), sort_keys=False))
    return [str(ds), str(acc)]


def export_config(stack: str, data: Path, out: Path, settings: ExportSettings | None = None) -> list[str]:
    """Write the stack's config (and its data export) under ``out``; returns the files."""
    from compassnav.data.exports import export

    if stack not in STACKS:
        raise ValueError(f"unknown stack {stack!r}; expected one of {', '.join(STACKS)}")
    s = settings or ExportSettings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = _write_trl(out, s)
    root = out / stack
    root.mkdir(exist_ok=True)
    if stack == "easyr1":
        report = export(data, "easyr1", root / "data", overwrite=True)
        tpl = root / "nav.jinja"
        tpl.write_text(FORMAT_TEMPLATE)
        cfg = easyr1_config(s, str((root / "data").resolve()), str(tpl.resolve()))
        files += [str(tpl), str(root / "data")]
    else:
        report = export(data, "llamafactory", root / "data", overwrite=True)
        cfg = llamafactory_config(s, str((root / "data").resolve()), str((out / "trl" / "ds_z2.json").resolve()))
        files += [str(root / "data" / "dataset_info.json")]
    path = root / ("config.yaml" if stack == "easyr1" else "sft.yaml")
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    files.append(str(path))
    (root / "README.txt").write_text(launch_command(stack, path) + "\n")
    del report
    return files


def launch_command(stack: str, config: Path) -> str:
    if stack == "easyr1":
        return f"python3 -m verl.trainer.main config={config}"
    return f"FORCE_TORCHRUN=1 llamafactory-cli train {config}"
