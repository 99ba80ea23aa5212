"""Training configs and bad input: refused before any training starts, with a clear message.

Also the tiny model round trip, the CLI wiring, and the exported cluster configs checked
against the frameworks' documented keys.
"""

from __future__ import annotations

import json
from pathlib import Path

import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)
import yaml
from typer.testing import CliRunner  # noqa: E402

from compassnav.cli.main import app  # noqa: E402
from compassnav.config import ConfigError, load_config  # noqa: E402
from compassnav.train.config import RFTConfig, SFTConfig  # noqa: E402
from compassnav.train.toy import write_toy_rft_set  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    from compassnav.train.tiny import build_tiny_model

    return build_tiny_model(tmp_path_factory.mktemp("tiny") / "model", seed=0)


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> Path:
    return write_toy_rft_set(tmp_path_factory.mktemp("toy") / "rft", samples=4)


@pytest.fixture(scope="module")
def toy_val(tmp_path_factory) -> Path:
    """A held-out set for ``toy``: another scene."""
    return write_toy_rft_set(tmp_path_factory.mktemp("toy_val") / "rft", samples=3, seed=1, scene_id="toy/1")


def test_defaults_are_the_papers() -> None:
    sft, rft = SFTConfig(), RFTConfig()
    assert (sft.lora.r, sft.lora.alpha, sft.lora.dropout) == (64, 128, 0.05)
    assert (sft.learning_rate, sft.lr_scheduler_type, sft.warmup_ratio, sft.num_train_epochs, sft.max_length) == (
        2e-4, "cosine", 0.03, 3.0, 4096)
    assert (rft.num_generations, rft.beta, rft.temperature, rft.top_p) == (5, 1e-2, 1.0, 0.99)
    assert (rft.learning_rate, rft.weight_decay, rft.global_batch_size) == (1e-6, 1e-2, 128)
    assert (rft.reward.kind, rft.reward.w_acc, rft.reward.w_fmt) == ("gap_aware", 0.9, 0.1)
    assert rft.completions_per_step == 640 and rft.gradient_accumulation_steps == 160


def test_yaml_config_refuses_unknown_keys_and_applies_overrides(tmp_path: Path) -> None:
    path = tmp_path / "rft.yaml"
    path.write_text(yaml.safe_dump({"reward": {"kind": "binary", "tau": 0.2}, "max_steps": 3}))
    cfg = load_config(RFTConfig, path, ["reward.beta_max=0.5"])
    assert (cfg.reward.kind, cfg.reward.tau, cfg.reward.beta_max, cfg.max_steps) == ("binary", 0.2, 0.5, 3)
    path.write_text(yaml.safe_dump({"lora": {"rank": 8}}))
    with pytest.raises(ConfigError, match="lora.rank"):
        load_config(RFTConfig, path)
    with pytest.raises(ConfigError, match="per_device_train_batch_size"):
        load_config(RFTConfig, None, ["global_batch_size=3", "num_generations=5", "per_device_train_batch_size=4"])


def test_tiny_model_reloads_with_from_pretrained(tiny: Path) -> None:
    from transformers import Qwen2_5_VLForConditionalGeneration

    from compassnav.train.models import load_model

    model, processor = load_model(tiny)
    again = Qwen2_5_VLForConditionalGeneration.from_pretrained(tiny)
    assert model.num_parameters() == again.num_parameters() < 400_000
    tok = processor.tokenizer
    assert [tok.decode([i]) for i in tok.encode("<answer>12</answer>")][2:4] == ["1", "2"]
    assert "{% generation %}" in processor.chat_template


def test_a_directory_that_is_not_qwen25_vl_is_refused(tmp_path: Path, toy: Path) -> None:
    from compassnav.train.models import ModelDirError, check_model_dir
    from compassnav.train.sft import run_sft

    with pytest.raises(ModelDirError, match="no config.json"):
        check_model_dir(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"model_type": "llama"}))
    with pytest.raises(ModelDirError, match="not a Qwen2.5-VL"):
        run_sft(SFTConfig(target="action-only"), toy, tmp_path, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # refused before the run directory is made


def test_lora_target_matching_the_vision_tower_is_refused(tiny: Path) -> None:
    from compassnav.train.config import LoraSettings
    from compassnav.train.models import load_model, lora_targets

    model, _ = load_model(tiny)
    chosen = lora_targets(model, LoraSettings())
    assert chosen and all("language_model" in n for n in chosen)
    assert {n.rsplit(".", 1)[1] for n in chosen} == {"q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj"}
    with pytest.raises(ValueError, match="vision-tower"):
        lora_targets(model, LoraSettings(target_modules=["gate_proj", "up_proj", "down_proj"]))
    with pytest.raises(ValueError, match="matches no linear"):
        lora_targets(model, LoraSettings(target_modules="nothing_here"))


def test_rft_set_without_distances_is_refused(tmp_path: Path, tiny: Path) -> None:
    from compassnav.train.datasets import TrainDataError
    from compassnav.train.rft import run_rft

    data = write_toy_rft_set(tmp_path / "nodist", samples=2, with_distances=False)
    with pytest.raises(TrainDataError, match="no candidate distances"):
        run_rft(RFTConfig(), data, tiny, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_sft_set_without_answers_is_refused(tmp_path: Path, tiny: Path, toy: Path) -> None:
    from compassnav.train.datasets import TrainDataError, sft_rows
    from compassnav.train.sft import run_sft

    with pytest.raises(TrainDataError, match="no teacher response.*target=action-only"):
        run_sft(SFTConfig(), toy, tiny, tmp_path / "out")
    rows = sft_rows(toy, "action-only")
    assert rows[0]["completion"][0]["content"][0]["text"] == "<answer>1</answer>"


def test_cli_refuses_bad_input_in_one_line(tmp_path: Path, toy: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["train", "sft", "--data", str(toy), "--model", str(tmp_path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "no config.json" in res.output
    res = runner.invoke(app, ["train", "rft", "--data", str(toy), "--model", str(tmp_path), "--out", str(tmp_path / "o"),
                              "--set", "reward.kind=nearest"])
    assert res.exit_code == 2 and "reward.kind" in res.output


# Keys of the frameworks' config classes (read from their source; see compassnav/train/export.py):
# hiyouga/EasyR1 b44b311 verl/trainer/config.py, verl/workers/{actor,rollout,reward}/config.py.
EASYR1_KEYS = {
    "data": {"train_files", "val_files", "prompt_key", "answer_key", "image_key", "video_key", "image_dir",
             "video_fps", "max_prompt_length", "max_response_length", "rollout_batch_size",
             "mini_rollout_batch_size", "val_batch_size", "format_prompt", "override_chat_template", "shuffle",
             "seed", "min_pixels", "max_pixels", "filter_overlong_prompts", "filter_overlong_prompts_workers"},
    "algorithm": {"gamma", "lam", "adv_estimator", "disable_kl", "use_kl_loss", "kl_penalty", "kl_coef", "kl_type",
                  "kl_horizon", "kl_target", "online_filtering", "filter_key", "filter_low", "filter_high"},
    "trainer": {"total_epochs", "max_steps", "project_name", "experiment_name", "logger", "nnodes", "n_gpus_per_node",
                "max_try_make_batch", "critic_warmup", "val_freq", "val_before_train", "val_only",
                "val_generations_to_log", "save_freq", "save_limit", "save_model_only", "save_checkpoint_path",
                "load_checkpoint_path", "ray_timeline", "find_last_checkpoint"},
    "worker.actor": {"strategy", "global_batch_size", "micro_batch_size_per_device_for_update",
                     "micro_batch_size_per_device_for_experience", "max_grad_norm", "clip_ratio_low", "clip_ratio_high",
                     "clip_ratio_dual", "loss_avg_mode", "loss_type", "ppo_epochs", "padding_free", "dynamic_batching",
                     "ulysses_size", "use_torch_compile", "model", "optim", "fsdp", "offload"},
    "worker.actor.model": {"model_path", "tokenizer_path", "override_config", "enable_gradient_checkpointing",
                           "trust_remote_code", "freeze_vision_tower", "lora"},
    "worker.actor.optim": {"lr", "betas", "weight_decay", "strategy", "lr_warmup_ratio", "lr_warmup_steps",
                           "min_lr_ratio", "lr_scheduler_type", "training_steps"},
    "worker.rollout": {"name", "n", "temperature", "top_p", "top_k", "seed", "limit_images", "dtype",
                       "gpu_memory_utilization", "ignore_eos", "enforce_eager", "enable_chunked_prefill",
                       "tensor_parallel_size", "max_model_len", "max_num_batched_tokens", "disable_log_stats",
                       "disable_tqdm", "val_override_config", "prompt_length", "response_length", "trust_remote_code"},
    "worker.reward": {"reward_function", "reward_function_kwargs", "skip_special_tokens", "num_cpus",
                      "reward_function_name"},
}
# hiyouga/LLaMA-Factory ff6d4d1 src/llamafactory/hparams/{model,data,finetuning}_args.py (the part used here);
# the rest are transformers' Seq2SeqTrainingArguments, checked against the installed class.
LLAMAFACTORY_KEYS = {
    "model_name_or_path", "image_max_pixels", "trust_remote_code", "stage", "finetuning_type", "lora_rank",
    "lora_alpha", "lora_dropout", "lora_target", "freeze_vision_tower", "dataset", "dataset_dir", "template",
    "cutoff_len", "preprocessing_num_workers", "plot_loss", "overwrite_output_dir",  # training_args.py
}
# transformers keys of LLaMA-Factory's range (transformers 4.55-5.8) that a newer installed
# transformers may lack: warmup_ratio (deprecated in 5.0, removed in 5.2; LLaMA-Factory's examples use it).
TRANSFORMERS_4_KEYS = {"warmup_ratio"}


def _section(cfg: dict, dotted: str) -> dict:
    for part in dotted.split("."):
        cfg = cfg[part]
    return cfg


def test_export_easyr1_config_uses_easyr1_keys_and_our_reward(tmp_path: Path, toy: Path, toy_val: Path) -> None:
    from compassnav.data.exports import check_export
    from compassnav.reward.adapters import adapter_path

    res = CliRunner().invoke(app, ["train", "export-config", "--stack", "easyr1", "--data", str(toy), "--val-data", str(toy_val),
                                   "--out", str(tmp_path), "--set", "rft.reward.kind=binary"])
    assert res.exit_code == 0, res.output
    cfg = yaml.safe_load((tmp_path / "easyr1" / "config.yaml").read_text())
    assert set(cfg) == {"data", "algorithm", "worker", "trainer"}
    for section, keys in EASYR1_KEYS.items():
        assert set(_section(cfg, section)) <= keys, section
    assert (cfg["worker"]["rollout"]["n"], cfg["algorithm"]["kl_coef"], cfg["worker"]["actor"]["optim"]["lr"]) == (5, 1e-2, 1e-6)
    assert (cfg["data"]["prompt_key"], cfg["data"]["answer_key"], cfg["data"]["image_key"]) == ("problem", "answer", "images")
    assert cfg["data"]["max_pixels"] == 5_000_000 and cfg["worker"]["actor"]["global_batch_size"] == 128
    fn = cfg["worker"]["reward"]["reward_function"]
    # the adapter, copied into the export (paths are relative to it: no path of this machine)
    assert fn == "easyr1/compassnav_reward.py:compute_score"
    assert (tmp_path / fn.split(":")[0]).read_text() == Path(adapter_path("easyr1").split(":")[0]).read_text()
    assert cfg["worker"]["reward"]["reward_function_kwargs"]["kind"] == "binary"
    assert (tmp_path / cfg["data"]["format_prompt"]).read_text().strip() == "{{ content | trim }}"
    assert check_export(tmp_path / cfg["data"]["train_files"], "easyr1") == 4
    assert check_export(tmp_path / cfg["data"]["val_files"], "easyr1") == 3  # the held-out set, not the training set
    ds = json.loads((tmp_path / "trl" / "ds_z2.json").read_text())
    assert ds["zero_optimization"]["stage"] == 2
    acc = yaml.safe_load((tmp_path / "trl" / "accelerate.yaml").read_text())
    assert acc["distributed_type"] == "DEEPSPEED" and acc["num_machines"] == 1


def test_export_llamafactory_config_uses_its_keys(tmp_path: Path, toy: Path) -> None:
    from transformers import Seq2SeqTrainingArguments

    from compassnav.data.exports import check_export

    res = CliRunner().invoke(app, ["train", "export-config", "--stack", "llamafactory", "--data", str(toy), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    cfg = yaml.safe_load((tmp_path / "llamafactory" / "sft.yaml").read_text())
    hf_keys = set(Seq2SeqTrainingArguments.__dataclass_fields__) | TRANSFORMERS_4_KEYS
    assert set(cfg) - LLAMAFACTORY_KEYS <= hf_keys, sorted(set(cfg) - LLAMAFACTORY_KEYS - hf_keys)
    assert (cfg["lora_rank"], cfg["lora_alpha"], cfg["cutoff_len"], cfg["num_train_epochs"]) == (64, 128, 4096, 3.0)
    assert cfg["per_device_train_batch_size"] * cfg["gradient_accumulation_steps"] * 8 == 128
    info = json.loads((tmp_path / cfg["dataset_dir"] / "dataset_info.json").read_text())
    assert info[cfg["dataset"]]["formatting"] == "sharegpt"
    assert check_export(tmp_path / cfg["dataset_dir"], "llamafactory") == 4
    assert (tmp_path / cfg["deepspeed"]).is_file()


def test_metrics_names_and_the_plot_of_several_runs(tmp_path: Path) -> None:
    from compassnav.train.metrics import normalise

    row = normalise({"rewards/compassnav_gap_aware_accuracy/mean": 0.5, "learning_rate": 1e-6,
                     "completions/mean_length": 7.0, "reward": 0.4, "kl": 0.01})
    assert (row["reward_accuracy_mean"], row["lr"], row["completion_length"], row["reward"]) == (0.5, 1e-6, 7.0, 0.4)
    runs = []
    for name, slope in (("gap_aware", 0.05), ("binary", 0.02)):
        run = tmp_path / name
        run.mkdir()
        (run / "metrics.jsonl").write_text("".join(json.dumps({"step": s, "reward": 0.2 + slope * s}) + "\n" for s in range(1, 11)))
        runs.append(str(run))
    res = CliRunner().invoke(app, ["train", "plot", *runs, "--out", str(tmp_path / "curves.png"), "--smooth", "3"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG"
    res = CliRunner().invoke(app, ["train", "plot", runs[0], "--key", "loss", "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "logged no 'loss'" in res.output


def test_rft_set_smaller_than_one_optimizer_step_is_refused(tmp_path: Path, tiny: Path, toy: Path) -> None:
    """With the paper's global batch (128 prompts) a 4-prompt set gives TRL no optimizer step
    at all; that used to end "successfully" with an untrained model."""
    from compassnav.train.datasets import TrainDataError
    from compassnav.train.rft import build_rft_trainer

    with pytest.raises(TrainDataError, match="global_batch_size"):
        build_rft_trainer(RFTConfig(), toy, tiny, tmp_path / "rft")


def test_a_damaged_metrics_line_is_named_with_its_file_and_line(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.jsonl").write_text('{"step": 1, "reward": 0.1}\n{"step": 2, "rew\n')
    res = CliRunner().invoke(app, ["train", "plot", str(run), "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and f"{run / 'metrics.jsonl'}:2: not a JSON line" in res.output, res.output
    assert "Traceback" not in res.output
