"""The gap-aware hybrid reward of CompassNav (paper §4.2, eqs. 2-4), its baselines,
answer parsing, and adapters for TRL, EasyR1 and verl.

Pure Python + numpy; imports nothing of the project but :mod:`compassnav.config`.
"""

from compassnav.reward.answer import ParsedAnswer, format_reward, parse_answer
from compassnav.reward.batched import (
    NO_CHOICE,
    PaddedBatch,
    batch_accuracy,
    batch_binary,
    batch_certainty,
    batch_gap_aware,
    batch_minmax,
    pad_batch,
)
from compassnav.reward.config import RewardConfig, RewardKind
from compassnav.reward.distances import (
    DistanceFormatError,
    DistanceVector,
    encode_ground_truth,
    parse_distances,
)
from compassnav.reward.functions import (
    accuracy_reward,
    binary_reward,
    certainty,
    gap_aware_reward,
    minmax_reward,
    softmax_score,
)
from compassnav.reward.scoring import RewardBreakdown, score_batch, score_response

__all__ = [
    "NO_CHOICE",
    "DistanceFormatError",
    "DistanceVector",
    "PaddedBatch",
    "ParsedAnswer",
    "RewardBreakdown",
    "RewardConfig",
    "RewardKind",
    "accuracy_reward",
    "batch_accuracy",
    "batch_binary",
    "batch_certainty",
    "batch_gap_aware",
    "batch_minmax",
    "binary_reward",
    "certainty",
    "encode_ground_truth",
    "format_reward",
    "gap_aware_reward",
    "minmax_reward",
    "pad_batch",
    "parse_answer",
    "parse_distances",
    "score_batch",
    "score_response",
    "softmax_score",
]
