"""Adapters, each called exactly the way its framework calls it."""

from __future__ import annotations

import importlib.util
import json
import math
from types import ModuleType

import pytest
from pydantic import ValidationError

from compassnav.reward import (
    DistanceFormatError,
    RewardConfig,
    encode_ground_truth,
    gap_aware_reward,
)
from compassnav.reward.adapters import adapter_path, make_trl_reward_func

DISTANCES = [{"0": 5.0, "1": 1.0, "2": 2.0}, [None, 3.0, 3.0, 3.0]]
RESPONSES = ["<think>left</think><answer>2</answer>", "<think>?</think><answer>1</answer>"]


def load_by_path(framework: str) -> ModuleType:
    """Load ``file.py:compute_score`` the way EasyR1 / verl do: from the file path."""
    path, name = adapter_path(framework).rsplit(":", 1)
    spec = importlib.util.spec_from_file_location(f"custom_reward_{framework}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert name == "compute_score"
    return module


def expected_overall(distances: object, choice: int, cfg: RewardConfig) -> float:
    acc = gap_aware_reward(distances, choice, tau=cfg.tau, beta_max=cfg.beta_max, eps=cfg.eps)
    return cfg.w_acc * acc + cfg.w_fmt * 1.0


def test_trl_conversational_call() -> None:
    func = make_trl_reward_func()
    assert func.__name__ == "compassnav_gap_aware_overall"
    completions = [[{"role": "assistant", "content": r}] for r in RESPONSES]
    out = func(
        prompts=[[{"role": "user", "content": "p"}]] * 2,
        completions=completions,
        completion_ids=[[1, 2], [3]],
        distances=[json.dumps(DISTANCES[0]), DISTANCES[1]],
        goal=["chair", "bed"],
        trainer_state=None,
    )
    cfg = RewardConfig()
    assert out == pytest.approx([expected_overall(DISTANCES[0], 2, cfg), 0.9 / 3 + 0.1])


def test_trl_standard_and_multimodal_content_and_column_name() -> None:
    func = make_trl_reward_func(RewardConfig(kind="binary"), distances_column="action_to_goal_dis",
                                component="accuracy")
    parts = [{"role": "assistant", "content": [{"type": "text", "text": "<answer>1</answer>"}]}]
    out = func(prompts=["p", "p", "p"], completions=[parts, "<answer>2</answer>", 42],
               completion_ids=[[0]] * 3, action_to_goal_dis=[DISTANCES[0]] * 3)
    assert out == [1.0, 0.0, 0.0]
    with pytest.raises(KeyError, match="action_to_goal_dis"):
        func(prompts=["p"], completions=["x"], completion_ids=[[0]], distances=[[1.0]])


def test_easyr1_batch_call() -> None:
    module = load_by_path("easyr1")
    inputs = [
        {"response": r, "response_length": len(r), "ground_truth": encode_ground_truth(d)}
        for r, d in zip(RESPONSES, DISTANCES, strict=True)
    ]
    out = module.compute_score(inputs)
    assert [set(o) for o in out] == [{"overall", "accuracy", "format"}] * 2
    cfg = RewardConfig()
    assert out[0]["overall"] == pytest.approx(expected_overall(DISTANCES[0], 2, cfg))
    assert out[1]["accuracy"] == pytest.approx(1 / 3) and out[1]["format"] == 1.0
    # the ablation from EasyR1's reward_function_kwargs alone
    binary = module.compute_score(inputs, kind="binary")
    assert [o["accuracy"] for o in binary] == [0.0, 1.0]
    weighted = module.compute_score(inputs, kind="binary", format_weight=0.5)
    assert weighted[1]["overall"] == pytest.approx(1.0)
    with pytest.raises(ValidationError):
        module.compute_score(inputs, tua=0.2)


def test_verl_call() -> None:
    module = load_by_path("verl")
    gt = encode_ground_truth(DISTANCES[0], optimal_id=1)
    out = module.compute_score("compassnav/objectnav", RESPONSES[0], gt, {"split": "train"})
    assert out["score"] == pytest.approx(expected_overall(DISTANCES[0], 2, RewardConfig()))
    # distances from extra_info take precedence; parameters from reward_kwargs
    out = module.compute_score("x", "<think>a</think><answer>1</answer>", "<answer>1</answer>",
                               extra_info={"distances": [4.0, 1.0, 1.2]}, tau=0.2, beta_max=0.0)
    z = [math.exp(-d / 0.2) for d in (4.0, 1.0, 1.2)]
    assert out["accuracy"] == pytest.approx(z[1] / sum(z))
    assert module.compute_score("x", "<answer>0</answer>", gt, None, kind="minmax")["accuracy"] == 0.0


def test_adapters_never_crash_on_policy_text() -> None:
    module = load_by_path("easyr1")
    texts = ["", "<answer>", "<think></think><answer>99999999999</answer>", "\x00" * 10, "🙂" * 100]
    gt = encode_ground_truth([1.0, 2.0])
    out = module.compute_score([{"response": t, "response_length": 1, "ground_truth": gt} for t in texts])
    assert all(0.0 <= o["overall"] <= 1.0 for o in out)
    # well formed, but no such candidate: format credit only
    assert out[2] == pytest.approx({"overall": 0.1, "accuracy": 0.0, "format": 1.0})


def test_easyr1_sequential_single_input() -> None:
    module = load_by_path("easyr1")
    gt = encode_ground_truth([2.0, 1.0])
    one = module.compute_score({"response": RESPONSES[1], "response_length": 5, "ground_truth": gt})
    assert one == module.compute_score([{"response": RESPONSES[1], "ground_truth": gt}])[0]
    assert one["accuracy"] == 1.0


DEEP_JSON = {
    "5000-deep array": "[" * 5000 + "]" * 5000,
    "3000 nested wrappers": '{"distances": ' * 3000 + "[1.0]" + "}" * 3000,
    "too many wrappers": json.dumps({"distances": {"distances": {"distances": {"distances": {
        "distances": {"distances": [1.0]}}}}}}),
}


@pytest.mark.parametrize("ground_truth", DEEP_JSON.values(), ids=DEEP_JSON.keys())
def test_deeply_nested_distances_are_a_format_error(ground_truth: str) -> None:
    """A dataset bug, reported as one: DistanceFormatError, never a RecursionError."""
    easyr1, verl = load_by_path("easyr1"), load_by_path("verl")
    inputs = [{"response": RESPONSES[0], "response_length": 1, "ground_truth": ground_truth}]
    with pytest.raises(DistanceFormatError, match="nested too deeply|wrapped more than"):
        easyr1.compute_score(inputs)
    with pytest.raises(DistanceFormatError, match="nested too deeply|wrapped more than"):
        verl.compute_score("compassnav/objectnav", RESPONSES[0], ground_truth, {"split": "train"})
    with pytest.raises(DistanceFormatError, match="nested too deeply|wrapped more than"):
        verl.compute_score("x", RESPONSES[0], "{}", extra_info={"distances": ground_truth})


# The frameworks' own calling code, re-implemented from their source:
# hiyouga/EasyR1 b44b311b669bf1fd1aa2fc36f2251482ba33cb16 verl/workers/reward/function.py
# (AutoRewardManager: partial(fn, **reward_function_kwargs), convention from the module's
# REWARD_TYPE, default "batch"); volcengine/verl b178a3cd56f58b2d502255daba591e92833930a7
# verl/trainer/ppo/reward.py (_call_with_kwargs: reward_kwargs override call kwargs) and
# the reward loop's naive manager (keyword call, reward_router_address / tokenizer extras).
def test_easyr1_auto_reward_manager_convention() -> None:
    from functools import partial

    module = load_by_path("easyr1")
    assert getattr(module, "REWARD_TYPE", "batch") == "batch" and module.REWARD_NAME == "compassnav"
    reward_fn = partial(module.compute_score, **{"kind": "binary", "format_weight": 0.5})
    gt = encode_ground_truth(DISTANCES[0])
    scores = reward_fn([{"response": RESPONSES[0], "response_length": 7, "ground_truth": gt},
                        {"response": "<think>a</think><answer>1</answer>", "response_length": 7, "ground_truth": gt}])
    assert [s["overall"] for s in scores] == [pytest.approx(0.5), pytest.approx(1.0)]


def test_verl_custom_reward_function_convention() -> None:
    module = load_by_path("verl")
    reward_kwargs = {"kind": "binary"}  # +custom_reward_function.reward_kwargs.kind=binary

    def call_with_kwargs(raw_fn, extra_kwargs, *args, **kwargs):
        return raw_fn(*args, **{**kwargs, **extra_kwargs})

    gt = encode_ground_truth(DISTANCES[0], optimal_id=1)
    extra_info = {"sample_id": "ep0000/0/000", "num_turns": 1, "rollout_reward_scores": {}}
    out = call_with_kwargs(module.compute_score, reward_kwargs, data_source="compassnav/objectnav",
                           solution_str="<think>a</think><answer>1</answer>", ground_truth=gt,
                           extra_info=extra_info, reward_router_address=None, reward_model_tokenizer=None)
    assert out["score"] == pytest.approx(1.0) and out["accuracy"] == 1.0


def test_readme_training_stack_keys_are_current() -> None:
    """The README's EasyR1 / verl lines use the keys those frameworks read today."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "worker.reward.reward_type=" not in readme  # removed in EasyR1 (#558)
    assert "worker.reward.reward_function_kwargs=" in readme
    assert "+custom_reward_function.reward_kwargs." in readme
