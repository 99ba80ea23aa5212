"""``OUT/metrics.jsonl``: one JSON object per logged step, the same keys for every stack.

Each line has ``step`` and what the trainer logged, under stable names: ``loss``,
``lr``; for RFT ``reward`` (the mean total reward), ``reward_<component>_mean`` /
``_std`` per reward component, ``kl``, ``completion_length``. The trainer's own keys are
kept beside them. A resumed run first drops the lines after its checkpoint's step, so
the file reads as one uninterrupted curve.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from transformers import TrainerCallback

METRICS = "metrics.jsonl"
_COMPONENT = re.compile(r"^rewards/compassnav_[a-z_]+?_(overall|accuracy|format)/(mean|std)$")
RENAMES = {"learning_rate": "lr", "completions/mean_length": "completion_length"}


def normalise(logs: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in logs.items():
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        m = _COMPONENT.match(key)
        if m:
            out[f"reward_{m.group(1)}_{m.group(2)}"] = value
        elif key in RENAMES:
            out[RENAMES[key]] = value
        out[key] = value
    return out


class MetricsFileError(ValueError):
    """A line of ``metrics.jsonl`` is not a JSON object with an integer ``step``."""


def _rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a metrics file; a damaged line is an error naming the file and line."""
    rows = []
    for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (ValueError, RecursionError) as exc:
            raise MetricsFileError(f"{path}:{n}: not a JSON line ({exc})") from None
        if not isinstance(row, dict) or not isinstance(row.get("step"), int):
            raise MetricsFileError(f"{path}:{n}: not a metrics row (a JSON object with an integer 'step')")
        rows.append(row)
    return rows


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    path = Path(run_dir) / METRICS
    if not path.is_file():
        raise FileNotFoundError(f"{str(path)!r} does not exist: is {str(run_dir)!r} a training run?")
    return _rows(path)


class MetricsCallback(TrainerCallback):
    """Append one line per ``on_log`` (training logs only; the final summary is skipped)."""

    def __init__(self, out_dir: Path) -> None:
        self.path = Path(out_dir) / METRICS

    def on_train_begin(self, args, state, control, **kwargs):
        if self.path.is_file():  # a resumed run: keep the curve up to the checkpoint
            kept = [row for row in _rows(self.path) if row["step"] <= state.global_step]
            self.path.write_text("".join(json.dumps(row) + "\n" for row in kept))

    def on_log(self, args, state, control, logs=None, **kwargs):
        if not logs or not state.is_world_process_zero or "train_runtime" in logs:
            return
        row = {"step": state.global_step, "epoch": state.epoch, **normalise(logs)}
        with self.path.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
