"""Training that diverges stops at the step it diverged, keeping the checkpoints before it.

A run with a far too large learning rate (``learning_rate=1e300``) used to end with exit 0 and
a model of NaNs. :class:`FiniteGuard` checks the logged loss and gradient norm at every log and
the trainable weights after every optimizer step, before that step's checkpoint is written, so
every checkpoint on disk holds finite weights and the error names the step and the last one.
"""

from __future__ import annotations

import math
from pathlib import Path

from transformers import TrainerCallback

WATCHED_LOGS = ("loss", "grad_norm")
"""Logged values that must stay finite (TRL logs both for SFT and GRPO)."""


class TrainingDiverged(RuntimeError):
    """The loss, the gradient norm or a weight became NaN or infinite at a known step."""


def last_checkpoint(output_dir: str) -> str:
    """The newest ``checkpoint-N`` under ``output_dir``, as text for a message."""
    from compassnav.train.runs import checkpoint_to_resume

    found = checkpoint_to_resume(Path(output_dir).parent)
    return f"the last finite checkpoint is {found}" if found else "no checkpoint was written before it"


class FiniteGuard(TrainerCallback):
    """Raise :class:`TrainingDiverged` as soon as training produces a non-finite value."""

    def on_log(self, args, state, control, logs=None, **kwargs):
        for key in WATCHED_LOGS:
            value = (logs or {}).get(key)
            if isinstance(value, float) and not math.isfinite(value):
                raise TrainingDiverged(
                    f"training diverged at step {state.global_step}: {key} is {value}; "
                    f"{last_checkpoint(args.output_dir)} (lower the learning rate)")

    def on_step_end(self, args, state, control, model=None, **kwargs):
        import torch

        if model is None:
            return
        trained = [(name, param) for name, param in model.named_parameters() if param.requires_grad]
        if not trained:
            return
        finite = torch.stack([torch.isfinite(param).all() for _, param in trained])
        if bool(finite.all()):  # one device sync per step, not one per tensor
            return
        name = trained[int((~finite).nonzero()[0])][0]
        raise TrainingDiverged(
            f"training diverged at step {state.global_step}: weight {name} is not finite; "
            f"{last_checkpoint(args.output_dir)} (lower the learning rate)")
