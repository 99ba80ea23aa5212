"""The chat-endpoint layer on its own: one request body for the teacher and the ``openai``
policy, the answer mask as vLLM reads it, and cache keys that earlier runs' caches still
match (no server needed: nothing here sends a request)."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest

from compassnav.data.config import TeacherConfig
from compassnav.data.teacher import TeacherClient
from compassnav.endpoint import (
    EndpointConfig,
    EndpointSetupError,
    ResponseCache,
    chat_body,
    completions_url,
    image_url,
)
from compassnav.policy.base import Prompt
from compassnav.policy.openai import OpenAIConfig, OpenAIGenerator, jpeg_bytes
from compassnav.prompts import MAX_RESPONSE_TOKENS

URL = "http://127.0.0.1:9/v1"
PNG = bytes.fromhex("89504e470d0a1a0a") + b"pixels"
TEACHER_KEYS = ("f90decad9ae264cd7cd5b44de3d71834cafa9fc7faaba68536ee842790ad1e6f",
                "3cf17985aae7392e6ec5df57c0bf19f7d4878f7a353a159d2b89b3a455ee2990")
"""Keys the teacher gave (system "sys", user "user", image PNG, max_tokens 2048) before the
endpoint layer existed: a cache written then still answers the same requests."""


def test_teacher_requests_keep_their_cache_keys(tmp_path: Path) -> None:
    client = TeacherClient(TeacherConfig(url=URL, model="m", max_tokens=2048), ResponseCache(tmp_path / "c.jsonl"))
    try:
        keys = tuple(client.chat.key(client.body("sys", "user", PNG, attempt)) for attempt in (0, 1))
    finally:
        client.close()
    assert keys == TEACHER_KEYS


def test_the_teacher_and_the_policy_build_the_same_body(tmp_path: Path) -> None:
    """Same endpoint settings, same prompt and image: the same request, whoever asks (the
    policy adds only its mask)."""
    img = (np.arange(8 * 8 * 3) % 256).astype(np.uint8).reshape(8, 8, 3)
    policy = OpenAIGenerator(OpenAIConfig(url=URL, model="m", masking="none"), tmp_path / "p.jsonl")
    teacher = TeacherClient(TeacherConfig(url=URL, model="m"), ResponseCache(tmp_path / "t.jsonl"))
    try:
        ours = policy.body(Prompt("sys", "user"), [img], [0, 2])
        theirs = teacher.body("sys", "user", jpeg_bytes(img, policy.cfg.jpeg_quality), 0)
        assert ours == theirs and policy.client.key(ours) == teacher.chat.key(theirs)
    finally:
        policy.close()
        teacher.close()
    masked = OpenAIGenerator(OpenAIConfig(url=URL, model="m"), tmp_path / "m.jsonl")
    try:
        body = masked.body(Prompt("sys", "user"), [img], [0, 2])
    finally:
        masked.close()
    assert {k: v for k, v in body.items() if k != "structured_outputs"} == ours
    rx = re.compile(body["structured_outputs"]["regex"])
    assert rx.fullmatch("<think>x</think><answer>2</answer>") and not rx.fullmatch("<answer>1</answer>")


def test_body_images_and_masks() -> None:
    jpeg = b"\xff\xd8\xff\xe0rest"
    body = chat_body("m", "s", "u", [jpeg, PNG], temperature=0.5, max_tokens=64, valid_ids=[3], masking="guided_regex",
                     seed=2)
    parts = body["messages"][1]["content"]
    assert [p["type"] for p in parts] == ["image_url", "image_url", "text"] and parts[2]["text"] == "u"
    assert parts[0]["image_url"]["url"] == image_url(jpeg) and image_url(jpeg).startswith("data:image/jpeg;base64,")
    assert base64.b64decode(image_url(PNG).split(",", 1)[1]) == PNG and image_url(PNG).startswith("data:image/png")
    assert body["seed"] == 2 and body["guided_regex"].endswith("(3)</answer>") and "structured_outputs" not in body
    assert "seed" not in chat_body("m", "s", "u", [], temperature=0.0, max_tokens=64, seed=0)
    with pytest.raises(ValueError, match="offered ids"):
        chat_body("m", "s", "u", [], temperature=0.0, max_tokens=64, masking="structured_outputs")


def test_one_response_budget_and_setup_errors_name_the_option(tmp_path: Path) -> None:
    assert EndpointConfig().max_tokens == TeacherConfig().max_tokens == OpenAIConfig().max_tokens == MAX_RESPONSE_TOKENS
    assert MAX_RESPONSE_TOKENS == 2024
    assert completions_url(URL + "/") == URL + "/chat/completions" == completions_url(URL + "/chat/completions")
    with pytest.raises(EndpointSetupError, match=r"^openai\.url 'ftp://x' is not an http\(s\) URL"):
        OpenAIGenerator(OpenAIConfig(url="ftp://x"), tmp_path / "c.jsonl")
    with pytest.raises(EndpointSetupError, match="^--model is empty"):
        TeacherClient(TeacherConfig(url=URL, model=" "), ResponseCache(tmp_path / "c.jsonl"))
