"""Typed configuration of the reward (paper §4.2, equations 2-4).

One model selects the reward kind and its parameters, so the paper's reward ablation
(Table 5: binary vs min-max vs gap-aware; temperature and max-bonus sweeps) runs from a
YAML file or ``--set reward.kind=binary`` alone, in every trainer adapter.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from compassnav.config import StrictModel

RewardKind = Literal["gap_aware", "binary", "minmax"]
"""Which accuracy reward scores the chosen candidate (paper §4.2 and Figure 4)."""

DEFAULT_TAU = 0.5
"""Softmax temperature of eq. 2; the paper's ablation winner (Table 5, T = 0.5).
The authors' released code uses 0.2; the paper reports 0.5 as best."""

DEFAULT_BETA_MAX = 1.0
"""Maximum certainty bonus of eq. 4; the paper's ablation winner (Table 5, B = 1.0)."""

DEFAULT_EPS = 1e-6
"""Epsilon in the certainty denominator of eq. 3 (guards d1 = 0, i.e. at the goal)."""

DEFAULT_W_ACC = 0.9
DEFAULT_W_FMT = 0.1
"""Overall score = 0.9 x accuracy + 0.1 x format, as in the authors' released code."""


class RewardConfig(StrictModel):
    """Parameters of the accuracy reward and of the overall (accuracy + format) score.

    ``kind`` picks the accuracy reward: ``gap_aware`` (eqs. 2-4), or one of the paper's
    baselines ``binary`` (1 for the nearest candidate) and ``minmax`` (linear
    normalisation). ``tau``, ``beta_max`` and ``eps`` only affect ``gap_aware``.
    ``zero_is_last_key`` reads distance maps in the public Compass-Data layout, where
    the turn-around action (answer 0) is stored under the largest key.
    """

    kind: RewardKind = "gap_aware"
    tau: float = Field(DEFAULT_TAU, gt=0.0, description="softmax temperature (eq. 2)")
    beta_max: float = Field(DEFAULT_BETA_MAX, ge=0.0, description="maximum bonus (eq. 4)")
    eps: float = Field(DEFAULT_EPS, gt=0.0, description="certainty epsilon (eq. 3)")
    w_acc: float = Field(DEFAULT_W_ACC, ge=0.0, description="weight of the accuracy reward")
    w_fmt: float = Field(DEFAULT_W_FMT, ge=0.0, description="weight of the format reward")
    zero_is_last_key: bool = Field(
        False, description="public Compass-Data layout: answer 0 is stored under the last key"
    )

    @model_validator(mode="after")
    def _weights_keep_unit_range(self) -> RewardConfig:
        """w_acc + w_fmt <= 1 keeps the overall score in [0, 1], which GRPO logs assume."""
        if self.w_acc + self.w_fmt > 1.0 + 1e-12:
            raise ValueError(f"w_acc + w_fmt must be <= 1, got {self.w_acc} + {self.w_fmt}")
        return self
