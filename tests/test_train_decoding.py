"""Masked multiple-choice decoding: the regex for vLLM and the transformers logits processor."""

from __future__ import annotations

import re

import pytest
import torch
import transformers  # noqa: F401  (installed by make test: the [dev,train] extras)

from compassnav.models.decoding import AnswerChoiceLogitsProcessor, answer_choice_regex  # noqa: E402
from compassnav.train.tiny import build_tokenizer  # noqa: E402


@pytest.fixture(scope="module")
def tok():
    return build_tokenizer()


def test_regex_matches_only_valid_answers() -> None:
    rx = re.compile(answer_choice_regex([0, 1, 2, 12]))
    for ok in ("<answer>12</answer>", "<think>go left</think><answer>0</answer>", "<answer>2</answer>"):
        assert rx.fullmatch(ok), ok
    for bad in ("<answer>3</answer>", "<answer>13</answer>", "<answer>12</answer> extra", "<answer></answer>"):
        assert not rx.fullmatch(bad), bad
    with pytest.raises(ValueError, match="empty"):
        answer_choice_regex([])


def _allowed_after(proc, tok, prompt: str, generated: str) -> set[str] | None:
    p_ids = tok.encode(prompt, add_special_tokens=False)
    g_ids = tok.encode(generated, add_special_tokens=False)
    vocab = len(tok)
    scores = None
    for k in range(len(g_ids) + 1):  # step through generation as generate() would
        ids = torch.tensor([p_ids + g_ids[:k]])
        scores = proc(ids, torch.zeros(1, vocab))
    finite = torch.isfinite(scores[0]).nonzero().flatten().tolist()
    return None if len(finite) == vocab else {tok.decode([i]) for i in finite}


def test_processor_state_machine_handles_multi_digit_ids(tok) -> None:
    valid = [0, 1, 2, 12]
    prompt = "Reply <answer>k</answer>. <|im_start|>assistant\n"  # the prompt's <answer> is ignored

    def allowed(gen):
        return _allowed_after(AnswerChoiceLogitsProcessor(tok, valid), tok, prompt, gen)

    assert allowed("<think>hm</think>") is None  # free text before the answer
    assert allowed("<think>hm</think><answer>") == {"0", "1", "2"}
    assert allowed("<answer>1") == {"2", "</"}  # 1 is valid, 12 continues
    assert allowed("<answer>12") == {"</"}
    assert allowed("<answer>2") == {"</"}
    assert allowed("<answer>12</") == {"answer"}
    assert allowed("<answer>12</answer>") is None  # closed: free again


def test_processor_constrains_sampling_from_random_logits(tok) -> None:
    """Sampling from random scores through the processor always spells a valid answer."""
    proc = AnswerChoiceLogitsProcessor(tok, [3, 7, 10])
    gen = torch.Generator().manual_seed(0)
    prompt = tok.encode("<|im_start|>assistant\n", add_special_tokens=False)
    opened = tok.encode("<answer>", add_special_tokens=False)
    for _ in range(20):
        proc = AnswerChoiceLogitsProcessor(tok, [3, 7, 10])
        ids = list(prompt)
        for t in opened:  # the model writes "<answer>" one token per step
            proc(torch.tensor([ids]), torch.zeros(1, len(tok)))
            ids.append(t)
        for _ in range(6):
            scores = proc(torch.tensor([ids]), torch.randn(1, len(tok), generator=gen))
            nxt = int(torch.multinomial(torch.softmax(scores[0], -1), 1, generator=gen))
            ids = ids + [nxt]
            if tok.decode(ids).endswith("</answer>"):
                break
        text = tok.decode(ids[len(prompt):])
        assert re.fullmatch(r"<answer>(3|7|10)</answer>", text), text
