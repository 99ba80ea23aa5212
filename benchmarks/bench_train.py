"""Training throughput on the offline Qwen2.5-VL (``--preset tiny`` or ``small``), CPU: SFT samples/s, GRPO steps/s, and the
reward function's share of a GRPO step (target: < 1%).

Run: ``.venv/bin/python benchmarks/bench_train.py [--preset small] [--sft-steps 12] [--grpo-steps 6]``.
SFT: action-only, batch 4, full fine-tune. GRPO: 2 prompts x 5 generations, 8-token
completions, LoRA r8, the gap-aware reward (accuracy + format functions, timed inside
the trainer's calls). The first step of each run is a warm-up and is not counted.
Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from compassnav.config import load_config
from compassnav.train.config import RFTConfig, SFTConfig

TARGET_REWARD_SHARE = 0.01


class _StepTimer:
    def __init__(self) -> None:
        self.times: list[float] = []
        self._t = 0.0

    def on_step_begin(self, *a, **k):
        self._t = time.perf_counter()

    def on_step_end(self, *a, **k):
        self.times.append(time.perf_counter() - self._t)


def _callback(timer: _StepTimer):
    from transformers import TrainerCallback

    class CB(TrainerCallback):
        def on_step_begin(self, args, state, control, **kwargs):
            timer.on_step_begin()

        def on_step_end(self, args, state, control, **kwargs):
            timer.on_step_end()

    return CB()


def _timed(fn, bucket: list[float]):
    def wrapped(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            bucket.append(time.perf_counter() - t)

    wrapped.__name__ = fn.__name__
    return wrapped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sft-steps", type=int, default=12)
    ap.add_argument("--grpo-steps", type=int, default=6)
    ap.add_argument("--preset", default="tiny", help="model size: tiny (282k) or small (4.7M)")
    args = ap.parse_args()

    from compassnav.train.rft import build_rft_trainer, reward_functions
    from compassnav.train.sft import build_sft_trainer
    from compassnav.train.tiny import build_tiny_model
    from compassnav.train.toy import write_toy_rft_set

    root = Path(tempfile.mkdtemp(prefix="bench_train_"))
    tiny = build_tiny_model(root / "model", size=args.preset)
    data = write_toy_rft_set(root / "toy", samples=16, best=None)
    batch = 4
    sft_cfg = load_config(SFTConfig, None, [
        "target=action-only", "lora.enabled=false", "learning_rate=2e-2", f"max_steps={args.sft_steps}",
        f"per_device_train_batch_size={batch}", "gradient_accumulation_steps=1", "save_steps=1000",
        "progress_bar=false", "merge=false"])
    trainer, processor = build_sft_trainer(sft_cfg, data, tiny, root / "sft")
    sft_timer = _StepTimer()
    trainer.add_callback(_callback(sft_timer))
    trainer.train()
    sft_dir = root / "sft" / "merged"
    trainer.model.save_pretrained(sft_dir)
    processor.save_pretrained(sft_dir)
    sft_steps = sft_timer.times[1:]

    rft_cfg = load_config(RFTConfig, None, [
        f"max_steps={args.grpo_steps}", "global_batch_size=2", "per_device_train_batch_size=10",
        "max_completion_length=8", "learning_rate=1.5e-3", "lora.r=8", "lora.alpha=16", "save_steps=1000",
        "progress_bar=false"])
    reward_time: list[float] = []
    funcs, _ = reward_functions(rft_cfg)
    trainer, _ = build_rft_trainer(rft_cfg, data, sft_dir, root / "rft",
                                   reward_funcs=[_timed(f, reward_time) for f in funcs])
    grpo_timer = _StepTimer()
    trainer.add_callback(_callback(grpo_timer))
    trainer.train()
    grpo_steps = grpo_timer.times[1:]
    per_step_reward = sum(reward_time[2:]) / max(1, len(grpo_steps))  # 2 functions per step
    grpo_step = sum(grpo_steps) / len(grpo_steps)
    share = per_step_reward / grpo_step
    print(json.dumps({
        "preset": args.preset,
        "sft_samples_per_s": round(batch * len(sft_steps) / sum(sft_steps), 2),
        "sft_step_s": round(sum(sft_steps) / len(sft_steps), 3),
        "grpo_steps_per_s": round(1 / grpo_step, 3),
        "grpo_step_s": round(grpo_step, 3),
        "grpo_completions_per_step": rft_cfg.completions_per_step,
        "reward_s_per_step": round(per_step_reward, 6),
        "reward_share": round(share, 5),
        "reward_share_target": TARGET_REWARD_SHARE,
        "reward_share_ok": share < TARGET_REWARD_SHARE,
    }))


if __name__ == "__main__":
    main()
