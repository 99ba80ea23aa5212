"""Compass-Data-SFT by distillation (paper §3.2): a teacher VLM acts as the policy.

The teacher (any OpenAI-compatible chat-completions endpoint: vLLM serving QVQ-72B,
SGLang, a hosted API) sees exactly what the student will see (the overlaid view and
the Appendix prompt) and its choice is executed with the controller. Every step is
recorded with the teacher's full ``<think>...</think><answer>k</answer>`` text (and
the oracle's distances, so SFT rows carry the same ground truth as RFT rows); only
steps of episodes that reach the goal become SFT samples, as in the paper.

Reliability: timeouts, connection errors, 429, 5xx and response bodies that are not a
chat completion are retried with backoff (``retries``);
answers that are not one valid ``<answer>k</answer>`` are counted as malformed and
re-asked; every response is cached on disk (JSONL keyed by a hash of the request) and
the writer is resumable, so a rerun after a crash repeats no request.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from compassnav.data.config import GenDataConfig, TeacherConfig
from compassnav.reward.answer import parse_answer


class TeacherError(RuntimeError):
    """The teacher endpoint refused the request for a reason retrying cannot fix."""


@dataclass
class TeacherCounters:
    requests: int = 0
    cache_hits: int = 0
    timeouts: int = 0
    http_errors: int = 0
    retries: int = 0
    bad_bodies: int = 0  # HTTP 200 whose body is not a chat completion (retried, never cached)
    malformed: int = 0  # answers that are not one valid <answer>k</answer> (re-asked)
    gave_up: int = 0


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
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._data: dict[str, str] = {}
        if self.path.exists():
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
    """Chat-completions client with retries, malformed-answer accounting and a disk cache."""

    def __init__(self, cfg: TeacherConfig, cache: ResponseCache, sleep: Callable[[float], None] = time.sleep) -> None:
        import httpx  # noqa: PLC0415

        self.cfg = cfg
        self.cache = cache
        self.counters = TeacherCounters()
        self._sleep = sleep
        self._httpx = httpx
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(cfg.api_key_env)
        if key:
            headers["Authorization"] = f"Bearer {key}"
        self._client = httpx.Client(timeout=cfg.timeout_s, headers=headers)
        base = cfg.url.rstrip("/")
        self.endpoint = base if base.endswith("/chat/completions") else base + "/chat/completions"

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

    @staticmethod
    def key(body: dict[str, Any]) -> str:
        return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()

    def _post(self, body: dict[str, Any]) -> str | None:
        """The response text, or None after exhausting retries. A body that does not
        parse as a chat completion is counted once in ``bad_bodies`` and retried."""
        httpx = self._httpx
        delay = self.cfg.backoff_s
        for attempt in range(self.cfg.retries + 1):
            if attempt:
                self.counters.retries += 1
                self._sleep(delay)
                delay *= 2
            self.counters.requests += 1
            try:
                resp = self._client.post(self.endpoint, json=body)
            except httpx.TimeoutException:
                self.counters.timeouts += 1
                continue
            except httpx.TransportError:
                self.counters.http_errors += 1
                continue
            if resp.status_code == 429 or resp.status_code >= 500:
                self.counters.http_errors += 1
                continue
            if resp.status_code >= 400:
                raise TeacherError(f"teacher answered HTTP {resp.status_code}: {resp.text[:300]}")
            try:
                return str(resp.json()["choices"][0]["message"]["content"] or "")
            except (ValueError, KeyError, IndexError, TypeError):
                self.counters.bad_bodies += 1
                continue
        self.counters.gave_up += 1
        return None

    def ask(self, system: str, user: str, image: bytes, num_actions: int) -> TeacherReply | None:
        """The teacher's reply with a valid choice in ``0..num_actions-1``, or None."""
        for attempt in range(self.cfg.malformed_retries + 1):
            body = self.body(system, user, image, attempt)
            key = self.key(body)
            text = self.cache.get(key)
            cached = text is not None
            if cached:
                self.counters.cache_hits += 1
            else:
                text = self._post(body)
                if text is None:  # nothing usable came back: nothing to cache
                    return None
                self.cache.put(key, text)
            parsed = parse_answer(text)
            if parsed.layout_ok and parsed.choice is not None and 0 <= parsed.choice < num_actions:
                return TeacherReply(text, parsed.choice, cached)
            self.counters.malformed += 1
        return None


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
) -> dict[str, Any]:
    """Run the teacher on ``episodes`` ObjectNav episodes; write SFT shards to ``out``."""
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
    client = TeacherClient(tcfg, ResponseCache(cache_path))
    runner = UnitRunner(cfg, seed)
    agent = DistillAgent(runner.sim, cfg, seed, client, runner.fields)
    done = episodes - len(writer.pending_units())
    try:
        for unit in writer.pending_units():
            result = agent.run_unit(runner, unit)
            writer.add(result)
            done += 1
            if on_unit is not None:
                on_unit(result, done, episodes)
    finally:
        client.close()
        runner.close()
        writer.extra["teacher_counts"] = asdict(client.counters)
        writer.write_manifest()
    writer.extra["teacher_counts"] = asdict(client.counters)
    return writer.close()
