"""The distillation teacher (paper §3.2): a VLM behind a chat endpoint answers each
decision with ``<think>...</think><answer>k</answer>``.

The teacher (any OpenAI-compatible chat-completions endpoint: vLLM serving QVQ-72B,
SGLang, a hosted API) sees exactly what the student will see (the overlaid view and the
Appendix prompt). Talking to the endpoint is the endpoint layer's
(:mod:`compassnav.endpoint`: the request body, timeouts, connection errors, 429, 5xx and
bodies that are not a chat completion retried with a capped backoff, ``Retry-After``
honoured up to the cap, a total deadline and a size limit per request, a time budget per
step, the disk cache). What is the teacher's own: an answer that is not one valid
``<answer>k</answer>`` is counted as malformed and re-asked, and only answers that parse
to a valid choice are cached (keyed by endpoint URL, model and request), so a rerun
repeats no useful request and never replays an outage's garbage. A step that gets no
reply at all raises :class:`~compassnav.endpoint.NoReply`; the run around it is
:mod:`compassnav.data.distill`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from compassnav.data.config import TeacherConfig
from compassnav.endpoint import (
    DEFAULT_STEP_BUDGET_S,
    MAX_RESPONSE_BYTES,
    ChatClient,
    ResponseCache,
    chat_body,
    validate_endpoint,
)
from compassnav.reward.answer import parse_answer

URL_OPTION, MODEL_OPTION = "--teacher-url", "--model"
"""How distill's CLI names the endpoint settings in an error."""


def validate_teacher(cfg: TeacherConfig) -> None:
    """Refuse up front what would fail every request (bad URL, empty model)."""
    validate_endpoint(cfg, URL_OPTION, MODEL_OPTION)


@dataclass(frozen=True)
class TeacherReply:
    text: str
    choice: int | None
    cached: bool


class TeacherClient:
    """The teacher on a :class:`~compassnav.endpoint.ChatClient`: malformed answers are
    counted and re-asked, valid ones cached under the step's first request."""

    def __init__(self, cfg: TeacherConfig, cache: ResponseCache, sleep: Callable[[float], None] = time.sleep,
                 step_budget_s: float = DEFAULT_STEP_BUDGET_S, max_bytes: int = MAX_RESPONSE_BYTES) -> None:
        validate_teacher(cfg)
        self.cfg = cfg
        self.chat = ChatClient(cfg, cache, sleep, step_budget_s, max_bytes)
        self.cache, self.counters = self.chat.cache, self.chat.counters

    def close(self) -> None:
        self.chat.close()

    def body(self, system: str, user: str, image: bytes, attempt: int) -> dict:
        """The request of ``attempt`` (0: the first ask; a re-ask after a malformed answer
        carries a seed, so it must not hit the same cache entry)."""
        return chat_body(self.cfg.model, system, user, [image], temperature=self.cfg.temperature,
                         max_tokens=self.cfg.max_tokens, seed=attempt)

    @staticmethod
    def _valid(text: str, num_actions: int) -> int | None:
        parsed = parse_answer(text)
        ok = parsed.layout_ok and parsed.choice is not None and 0 <= parsed.choice < num_actions
        return parsed.choice if ok else None

    def ask(self, system: str, user: str, image: bytes, num_actions: int) -> TeacherReply | None:
        """The teacher's reply with a valid choice in ``0..num_actions-1``; None when every
        answer was malformed; :class:`~compassnav.endpoint.NoReply` when no reply came at all."""
        deadline = self.chat.deadline()
        step_key = self.chat.key(self.body(system, user, image, 0))
        cached = self.cache.get(step_key)
        if cached is not None and self._valid(cached, num_actions) is not None:
            self.counters.cache_hits += 1
            return TeacherReply(cached, self._valid(cached, num_actions), True)
        for attempt in range(self.cfg.malformed_retries + 1):
            text = self.chat.post(self.body(system, user, image, attempt), deadline)
            choice = self._valid(text, num_actions)
            if choice is not None:  # kept under the step's first request: a rerun asks nothing
                self.cache.put(step_key, text)
                return TeacherReply(text, choice, False)
            self.counters.malformed += 1
        return None
