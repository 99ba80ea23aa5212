"""Compass-Data-SFT by distillation (paper §3.2): a teacher VLM acts as the policy.

The teacher (any OpenAI-compatible chat-completions endpoint: vLLM serving QVQ-72B,
SGLang, a hosted API) sees exactly what the student will see (the overlaid view and
the Appendix prompt) and its choice is executed with the controller. Every step is
recorded with the teacher's full ``<think>...</think><answer>k</answer>`` text (and
the oracle's distances, so SFT rows carry the same ground truth as RFT rows); only
steps of episodes that reach the goal become SFT samples, as in the paper.

Reliability (:mod:`compassnav.data.teacher_http`): timeouts, connection errors, 429,
5xx and bodies that are not a chat completion are retried with a capped backoff
(``Retry-After`` honoured up to the cap); each request has a total deadline and a size
limit, each step a time budget. A step that still gets no reply raises
:class:`TeacherUnavailable`, and its unit is recorded as *failed*: ``--resume`` retries
it, and the run exits non-zero until none is left. Answers that are not one valid
``<answer>k</answer>`` are counted as malformed and re-asked. Only answers that parse to
a valid choice are cached (JSONL keyed by endpoint URL, model and request), so a rerun
repeats no useful request and never replays an outage's garbage.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import time
import urllib.parse
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from compassnav.data.config import GenDataConfig, TeacherConfig
from compassnav.data.teacher_http import (  # noqa: F401  (re-exported)
    DEFAULT_STEP_BUDGET_S,
    MAX_BACKOFF_S,
    MAX_RESPONSE_BYTES,
    TeacherCounters,
    TeacherError,
    TeacherUnavailable,
    Transport,
)
from compassnav.reward.answer import parse_answer

URL_SCHEMES = ("http", "https")


class TeacherSetupError(ValueError):
    """The teacher options cannot work (bad URL, empty model, unusable cache): refused
    before any episode runs."""


def validate_teacher(cfg: TeacherConfig) -> None:
    """Refuse up front what would fail every request: a URL without http(s) scheme and
    host, an empty model name (the timeout's finiteness is the config's own check)."""
    url = urllib.parse.urlsplit(cfg.url)
    if url.scheme not in URL_SCHEMES or not url.hostname:
        raise TeacherSetupError(f"--teacher-url {cfg.url!r} is not an http(s) URL with a host, e.g. http://host:8000/v1")
    if not cfg.model.strip():
        raise TeacherSetupError("--model is empty: name the model the endpoint serves")


@dataclass(frozen=True)
class TeacherReply:
    text: str
    choice: int | None
    cached: bool


class ResponseCache:
    """Append-only JSONL ``{"key": ..., "text": ...}``; the last line per key wins.

    A torn last line (killed mid-write) is cut off on load, so the next record starts
    on a line of its own instead of being glued to the fragment and lost."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise TeacherSetupError(f"--cache {str(self.path)!r} is a directory; name a file (JSONL)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "ab"):  # writable now, not after the first paid request
                pass
        except OSError as exc:
            raise TeacherSetupError(f"--cache {str(self.path)!r} cannot be written: {exc.strerror or exc}") from None
        self._data: dict[str, str] = {}
        if self.path.stat().st_size:
            self._load()

    @staticmethod
    def _record(line: bytes) -> tuple[str, str] | None:
        try:
            rec = json.loads(line)
            return str(rec["key"]), str(rec["text"])
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError):
            return None

    def _load(self) -> None:
        raw = self.path.read_bytes()
        # split on b"\n" only: texts may hold U+2028 and friends, which splitlines() breaks on
        *lines, tail = raw.split(b"\n")
        for line in lines:
            rec = self._record(line)
            if rec is not None:
                self._data[rec[0]] = rec[1]
        if not tail:
            return
        rec = self._record(tail)
        with open(self.path, "r+b") as fh:
            if rec is None:  # torn record: drop it
                fh.truncate(len(raw) - len(tail))
            else:  # complete record whose newline was lost: keep it, end the line
                self._data[rec[0]] = rec[1]
                fh.seek(0, os.SEEK_END)
                fh.write(b"\n")
            fh.flush()
            os.fsync(fh.fileno())

    def get(self, key: str) -> str | None:
        return self._data.get(key)

    def put(self, key: str, text: str) -> None:
        self._data[key] = text
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps({"key": key, "text": text}, ensure_ascii=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def __len__(self) -> int:
        return len(self._data)


class TeacherClient:
    """Chat-completions client with retries, malformed-answer accounting and a disk cache.

    ``step_budget_s`` bounds one :meth:`ask` (every request, retry and wait); it is at
    least one request's timeout."""

    def __init__(self, cfg: TeacherConfig, cache: ResponseCache, sleep: Callable[[float], None] = time.sleep,
                 step_budget_s: float = DEFAULT_STEP_BUDGET_S, max_bytes: int = MAX_RESPONSE_BYTES) -> None:
        import httpx  # noqa: PLC0415

        validate_teacher(cfg)
        self.cfg = cfg
        self.cache = cache
        self.counters = TeacherCounters()
        self.step_budget_s = max(step_budget_s, cfg.timeout_s)
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(cfg.api_key_env)
        if key:
            headers["Authorization"] = f"Bearer {key}"
        self._client = httpx.Client(timeout=cfg.timeout_s, headers=headers)
        base = cfg.url.rstrip("/")
        self.endpoint = base if base.endswith("/chat/completions") else base + "/chat/completions"
        self.transport = Transport(self._client, self.endpoint, cfg.timeout_s, cfg.retries, cfg.backoff_s,
                                   self.counters, sleep, max_bytes)

    def close(self) -> None:
        self._client.close()

    def body(self, system: str, user: str, image: bytes, attempt: int) -> dict[str, Any]:
        mime = "image/jpeg" if image[:3] == b"\xff\xd8\xff" else "image/png"
        url = f"data:{mime};base64,{base64.b64encode(image).decode()}"
        body: dict[str, Any] = {
            "model": self.cfg.model,
            "messages": [
                {"role": "system", "content": system},
                {"role": "user", "content": [
                    {"type": "image_url", "image_url": {"url": url}},
                    {"type": "text", "text": user},
                ]},
            ],
            "temperature": self.cfg.temperature,
            "max_tokens": self.cfg.max_tokens,
        }
        if attempt:  # a re-ask after a malformed answer must not hit the same cache entry
            body["seed"] = attempt
        return body

    def key(self, body: dict[str, Any]) -> str:
        """Cache key: the endpoint URL and the whole request (model included), so answers
        of one server are never served for another."""
        return hashlib.sha256(json.dumps({"url": self.endpoint, "request": body}, sort_keys=True).encode()).hexdigest()

    @staticmethod
    def _valid(text: str, num_actions: int) -> int | None:
        parsed = parse_answer(text)
        ok = parsed.layout_ok and parsed.choice is not None and 0 <= parsed.choice < num_actions
        return parsed.choice if ok else None

    def ask(self, system: str, user: str, image: bytes, num_actions: int) -> TeacherReply | None:
        """The teacher's reply with a valid choice in ``0..num_actions-1``; None when every
        answer was malformed; :class:`TeacherUnavailable` when no reply came at all."""
        deadline = time.monotonic() + self.step_budget_s
        step_key = self.key(self.body(system, user, image, 0))
        cached = self.cache.get(step_key)
        if cached is not None and self._valid(cached, num_actions) is not None:
            self.counters.cache_hits += 1
            return TeacherReply(cached, self._valid(cached, num_actions), True)
        for attempt in range(self.cfg.malformed_retries + 1):
            text = self.transport.post(self.body(system, user, image, attempt), deadline)
            choice = self._valid(text, num_actions)
            if choice is not None:  # kept under the step's first request: a rerun asks nothing
                self.cache.put(step_key, text)
                return TeacherReply(text, choice, False)
            self.counters.malformed += 1
        return None


MAX_CONSECUTIVE_FAILED_UNITS = 3
"""A run stops after this many units in a row failed (the teacher is down): the rest
would only fail too, each after its full retries. ``--resume`` continues."""


def distill_dataset(
    cfg: GenDataConfig,
    tcfg: TeacherConfig,
    *,
    episodes: int,
    seed: int,
    out: str | Path,
    cache_path: str | Path,
    resume: bool = False,
    on_unit: Callable[[Any, int, int], None] | None = None,
    client: TeacherClient | None = None,
) -> dict[str, Any]:
    """Run the teacher on ``episodes`` episodes of ``cfg.task``; write SFT shards to ``out``.

    Everything that can be checked is checked before the output is touched (teacher
    options, the cache, the seed, the episodes); ``out`` is locked for the run. Units
    whose steps got no reply are recorded as failed; after
    :data:`MAX_CONSECUTIVE_FAILED_UNITS` in a row the run stops, its manifest
    ``in_progress``, for ``--resume`` to continue."""
    from compassnav.data.generate import check_run_arguments, check_units_fit_split  # noqa: PLC0415
    from compassnav.data.lock import exclusive  # noqa: PLC0415
    from compassnav.data.parallel import episodes_from_file  # noqa: PLC0415

    validate_teacher(tcfg)
    check_run_arguments(seed)
    if cfg.episodes_file:
        episodes = min(episodes, len(episodes_from_file(cfg.episodes_file)))
    else:
        check_units_fit_split(cfg, episodes)
    client = client or TeacherClient(tcfg, ResponseCache(cache_path))
    try:
        with exclusive(out, "run"):
            return _distill_locked(cfg, tcfg, client, episodes, seed, out, resume, on_unit)
    finally:
        client.close()


def _distill_locked(cfg: GenDataConfig, tcfg: TeacherConfig, client: TeacherClient, episodes: int, seed: int,
                    out: str | Path, resume: bool, on_unit: Callable[[Any, int, int], None] | None) -> dict[str, Any]:
    from compassnav.data.distill import DistillAgent  # noqa: PLC0415
    from compassnav.data.generate import first_scene_render_info  # noqa: PLC0415
    from compassnav.data.parallel import UnitRunner  # noqa: PLC0415
    from compassnav.data.provenance import environment  # noqa: PLC0415
    from compassnav.data.writer import DatasetWriter  # noqa: PLC0415

    config = cfg.model_dump(mode="json")
    config["teacher"] = tcfg.model_dump(mode="json")
    writer = DatasetWriter(out, num_units=episodes, seed=seed, config=config, kind="sft",
                           units_per_shard=cfg.units_per_shard, resume=resume,
                           environment=environment(first_scene_render_info(cfg)))
    runner = UnitRunner(cfg, seed)
    agent = DistillAgent(runner.sim, cfg, seed, client, runner.fields)
    pending = writer.pending_units()
    done, streak = episodes - len(pending), 0
    try:
        for unit in pending:
            result = agent.run_unit(runner, unit)
            writer.add(result)
            done += 1
            if on_unit is not None:
                on_unit(result, done, episodes)
            streak = streak + 1 if result.stats.error else 0
            if streak >= MAX_CONSECUTIVE_FAILED_UNITS:
                writer.run["stopped"] = f"{streak} units in a row failed: {result.stats.error}"
                break
    finally:
        runner.close()
        writer.extra["teacher_counts"] = asdict(client.counters)
        writer.write_manifest()
    return writer.close(allow_missing=streak >= MAX_CONSECUTIVE_FAILED_UNITS)
