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

The configs carry no path of the machine that wrote them: every file they name is given
relative to the export directory (launch from there; ``README.txt`` says how), and the
reward function is a copy of our EasyR1 adapter inside the export (it imports the
installed ``compassnav``). EasyR1 validates on ``data.val_files``: that is a held-out
export (``--val-data``, a set from other scenes), never the training set.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import yaml

from compassnav.reward.adapters import adapter_path
from compassnav.train.config import LM_PROJECTIONS, ExportSettings
from compassnav.train.heldout import data_identity

REWARD_FILE = "compassnav_reward.py"
"""The EasyR1 adapter's copy in the export (``easyr1/compassnav_reward.py:compute_score``)."""
EASYR1_REWARD = f"easyr1/{REWARD_FILE}:compute_score"
EASYR1_VAL = "easyr1/val"
DS_CONFIG = "trl/ds_z2.json"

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


def easyr1_config(s: ExportSettings, data_dir: str, template: str, val_dir: str = EASYR1_VAL,
                  reward_function: str = EASYR1_REWARD) -> dict[str, Any]:
    rft = s.rft
    r = rft.reward
    return {
        "data": {
            "train_files": data_dir, "val_files": val_dir,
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
                "reward_function": reward_function,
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
        # LLaMA-Factory's own examples' key: transformers 4.55-4.57 (which LLaMA-Factory accepts)
        # refuses a float warmup_steps; transformers >= 5.2 dropped warmup_ratio (README: rename it)
        "warmup_ratio": sft.warmup_ratio,
        "weight_decay": sft.weight_decay, "bf16": True, "gradient_checkpointing": True,
        "deepspeed": ds_path, "ddp_timeout": 180000000, "resume_from_checkpoint": None,
    }


def _write_trl(out: Path, s: ExportSettings) -> list[str]:
    (out / "trl").mkdir(parents=True, exist_ok=True)
    ds = out / DS_CONFIG
    ds.write_text(json.dumps(ds_zero2(), indent=2))
    acc = out / "trl" / "accelerate.yaml"
    acc.write_text(yaml.safe_dump(accelerate_config(s.n_gpus_per_node, DS_CONFIG), sort_keys=False))
    return [str(ds), str(acc)]


class ValDataError(ValueError):
    """No held-out set for EasyR1's ``val_files``, or one that shares scenes with the training data."""


def check_held_out(data: Path, val_data: Path | None) -> Path:
    """``val_data``, which must be given and share no scene with ``data`` (a score on
    training scenes measures memory, not navigation)."""
    if val_data is None:
        raise ValDataError(
            "EasyR1 validates on data.val_files: pass --val-data DIR, a Compass-Data set from held-out "
            "scenes (e.g. compassnav data generate --split val ...); the training set is never its own validation set")
    train, val = data_identity(Path(data)), data_identity(Path(val_data))
    shared = sorted(set(train.scene_ids) & set(val.scene_ids))
    if shared:
        raise ValDataError(f"--val-data {str(val_data)!r} shares {len(shared)} scene(s) with --data "
                           f"({', '.join(shared[:3])}{', ...' if len(shared) > 3 else ''}): it is not held-out")
    return Path(val_data)


def export_config(stack: str, data: Path, out: Path, settings: ExportSettings | None = None,
                  val_data: Path | None = None) -> list[str]:
    """Write the stack's config (and its data export, and for EasyR1 the held-out
    ``val_data`` export) under ``out``; returns the files. Paths in the configs are
    relative to ``out``."""
    from compassnav.data.exports import export

    if stack not in STACKS:
        raise ValueError(f"unknown stack {stack!r}; expected one of {', '.join(STACKS)}")
    val = check_held_out(data, val_data) if stack == "easyr1" else None
    if stack != "easyr1" and val_data is not None:
        raise ValDataError("--val-data is EasyR1's val_files; the LLaMA-Factory SFT config has no validation set")
    s = settings or ExportSettings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = _write_trl(out, s)
    root = out / stack
    root.mkdir(exist_ok=True)
    if stack == "easyr1":
        export(data, "easyr1", root / "data", overwrite=True)
        export(val, "easyr1", root / "val", overwrite=True)
        tpl = root / "nav.jinja"
        tpl.write_text(FORMAT_TEMPLATE)
        shutil.copyfile(adapter_path("easyr1").rsplit(":", 1)[0], root / REWARD_FILE)
        cfg = easyr1_config(s, f"{stack}/data", f"{stack}/nav.jinja", EASYR1_VAL, EASYR1_REWARD)
        files += [str(tpl), str(root / REWARD_FILE), str(root / "data"), str(root / "val")]
    else:
        export(data, "llamafactory", root / "data", overwrite=True)
        cfg = llamafactory_config(s, f"{stack}/data", DS_CONFIG)
        files += [str(root / "data" / "dataset_info.json")]
    name = "config.yaml" if stack == "easyr1" else "sft.yaml"
    path = root / name
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    files.append(str(path))
    (root / "README.txt").write_text(launch_text(stack, f"{stack}/{name}"))
    return files


def launch_command(stack: str, config: str) -> str:
    """The launch line, run from the export directory (the configs' paths are relative to it)."""
    if stack == "easyr1":
        return f"python3 -m verl.trainer.main config={config}"
    return f"FORCE_TORCHRUN=1 llamafactory-cli train {config}"


def launch_text(stack: str, config: str) -> str:
    where = ("EasyR1 installed (pip install -e . in its checkout) and compassnav installed: the "
             f"reward {stack}/{REWARD_FILE} imports it" if stack == "easyr1" else "LLaMA-Factory installed")
    note = ("" if stack == "easyr1" else
            "\nOn transformers >= 5.2 (no warmup_ratio any more) rename warmup_ratio to warmup_steps "
            "(a float below 1 is a ratio there).")
    return (f"Every path in {config} is relative to the export directory (the one holding {stack}/ "
            f"and trl/): copy it to the cluster and run from inside it, with {where}:\n\n"
            f"    cd <export directory>\n    {launch_command(stack, config)}\n{note}\n")
