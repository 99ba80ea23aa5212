"""The policies and Stop Agents a server hands its sessions.

A model (``openai:`` endpoint or ``local:`` checkpoint) is built once, when the server
starts, and shared by every session: a checkpoint is loaded once, an endpoint client
keeps its connections. A local model answers one request at a time (a lock: torch on
CPU gains nothing from concurrent generate calls and may run out of memory); an endpoint
client is called concurrently (vLLM batches). Baselines are cheap and stateful (the
random policy's generator), so each session gets its own, seeded by its id. Every call is
timed into the ``compassnav_model_latency_seconds`` histogram.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from compassnav.policy.base import Policy, PolicyInput, PolicyOutput, Prompt
from compassnav.policy.model import Generator, ModelPolicy
from compassnav.policy.openai import EndpointUnavailable
from compassnav.policy.spec import (
    MODEL_KINDS,
    STOP_KINDS,
    make_generator,
    make_policy,
    make_stop,
    parse_spec,
)
from compassnav.policy.stop import ModelStop, StopAgent, StopAnswer, StopInput
from compassnav.serve.config import ServeConfig
from compassnav.serve.metrics import ServerMetrics


class SharedGenerator:
    """A generator shared by sessions: closed once, by the server; serialised if local."""

    def __init__(self, inner: Generator, serialise: bool) -> None:
        self.inner, self.name = inner, inner.name
        self._lock = threading.Lock() if serialise else None

    def generate(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> str:
        """The model's text; no answer at all (the endpoint failed after its retries) is
        :class:`EndpointUnavailable` (a 502), not an invalid answer: evaluation executes the
        default move then, but a robot must not drive blind while the model is down."""
        if self._lock is None:
            text = self.inner.generate(prompt, images, valid_ids)
        else:
            with self._lock:
                text = self.inner.generate(prompt, images, valid_ids)
        if text is None:
            raise EndpointUnavailable(f"{self.name} gave no answer")
        return text

    def stats(self) -> dict[str, int]:
        return self.inner.stats()

    def close(self) -> None:
        """Sessions close their policy: that must not close the shared model."""

    def shutdown(self) -> None:
        self.inner.close()


def _as_role(exc: EndpointUnavailable, role: str) -> EndpointUnavailable:
    exc.role = role
    return exc


class TimedPolicy:
    def __init__(self, inner: Policy, metrics: ServerMetrics) -> None:
        self.inner, self.metrics, self.name = inner, metrics, inner.name

    def begin_episode(self, episode_id: str) -> None:
        self.inner.begin_episode(episode_id)

    def act(self, inp: PolicyInput) -> PolicyOutput:
        with self.metrics.model_call("policy"):
            try:
                return self.inner.act(inp)
            except EndpointUnavailable as exc:
                raise _as_role(exc, "policy") from None

    def close(self) -> None:
        self.inner.close()


class TimedStop:
    def __init__(self, inner: StopAgent, metrics: ServerMetrics) -> None:
        self.inner, self.metrics, self.name, self.is_model = inner, metrics, inner.name, inner.is_model

    def ask(self, inp: StopInput) -> StopAnswer:
        with self.metrics.model_call("stop"):
            try:
                return self.inner.ask(inp)
            except EndpointUnavailable as exc:  # one model may serve both: say whose call failed
                raise _as_role(exc, "stop") from None

    def close(self) -> None:
        self.inner.close()


class Agents:
    """Builds each session's policy and Stop Agent from the server's specs."""

    def __init__(self, cfg: ServeConfig, metrics: ServerMetrics, cache_dir: Path) -> None:
        self.cfg, self.metrics = cfg, metrics
        self.policy_spec = parse_spec(cfg.policy)
        self.stop_spec = parse_spec(cfg.stop, STOP_KINDS)
        self._models: dict[str, SharedGenerator] = {}
        for i, spec in enumerate((self.policy_spec, self.stop_spec)):
            if spec.kind in MODEL_KINDS and str(spec) not in self._models:
                gen = make_generator(spec, cfg.openai, cfg.local, cache_dir / f"model{i}.jsonl")
                self._models[str(spec)] = SharedGenerator(gen, serialise=spec.kind == "local")

    def policy(self, session_id: str) -> Policy:
        spec = self.policy_spec
        if spec.kind in MODEL_KINDS:
            inner: Policy = ModelPolicy(self._models[str(spec)])
        else:
            inner = make_policy(spec, seed=self.cfg.seed, openai_cfg=self.cfg.openai, local_cfg=self.cfg.local,
                                cache_path=Path("unused"))
        inner.begin_episode(session_id)
        return TimedPolicy(inner, self.metrics)

    def stop(self) -> StopAgent:
        spec = self.stop_spec
        if spec.kind in MODEL_KINDS:
            inner: StopAgent = ModelStop(self._models[str(spec)])
        else:
            inner = make_stop(spec, openai_cfg=self.cfg.openai, local_cfg=self.cfg.local, cache_path=Path("unused"),
                              min_goal_pixels=self.cfg.min_goal_pixels)
        return TimedStop(inner, self.metrics)

    def close(self) -> None:
        for gen in self._models.values():
            gen.shutdown()
