"""The model layer's one set of generation defaults: the local policy, offline evaluation
and RFT all answer within the same response budget (the authors' 2,024 tokens), greedy
and masked unless told otherwise. No torch needed."""

from __future__ import annotations

import inspect

from compassnav.models import GenerationConfig
from compassnav.policy.local import LocalConfig
from compassnav.prompts import MAX_RESPONSE_TOKENS
from compassnav.train.config import RFTConfig
from compassnav.train.evaluate import evaluate_models, generate_answers


def test_one_response_budget() -> None:
    assert MAX_RESPONSE_TOKENS == 2024  # paper Appendix "Training Configurations": max response 2,024
    assert GenerationConfig().max_new_tokens == LocalConfig().max_new_tokens == MAX_RESPONSE_TOKENS
    assert RFTConfig().max_completion_length == MAX_RESPONSE_TOKENS


def test_the_local_policy_and_evaluation_share_the_generation_defaults() -> None:
    local = LocalConfig(path="ckpt")
    assert local.model_dump(exclude={"path"}) == GenerationConfig().model_dump()
    assert GenerationConfig().masked and GenerationConfig().temperature == 0.0
    for fn in (evaluate_models, generate_answers):  # no budget or masking of their own
        params = inspect.signature(fn).parameters
        assert params["generation"].default is None
        assert not {"max_new_tokens", "masked", "temperature"} & set(params)
