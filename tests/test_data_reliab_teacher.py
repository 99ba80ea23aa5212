"""Issue 10, the teacher: failed units and their retry by --resume, the cache, deadlines,
backoff, size limits and up-front validation, against a real HTTP server on 127.0.0.1."""

from __future__ import annotations

import json
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from compassnav.data.config import TeacherConfig
from compassnav.data.teacher import TeacherClient
from compassnav.data.writer import read_manifest
from compassnav.endpoint import MAX_BACKOFF_S, ResponseCache
from compassnav.endpoint import NoReply as TeacherUnavailable
from reliab_helpers import SMALL, assert_one_line_error, cli, edit_manifest, generate, invoke
from test_data_fixtures import png

TRICKLE_BYTES = 200
TRICKLE_PAUSE_S = 0.05  # the whole trickled reply would take TRICKLE_BYTES * this = 10 s
HUGE_BYTES = 2 << 20
PROMPT = "Current observation has 3 potential actions"


def _reply(content) -> bytes:
    return json.dumps({"choices": [{"index": 0, "message": {"role": "assistant", "content": content}}]}).encode()


class Handler(BaseHTTPRequestHandler):
    """A chat-completions endpoint whose behaviour (``mode``) each test sets."""

    mode = "ok"
    calls: list[dict] = []

    def log_message(self, *args) -> None:
        pass

    def _send(self, status: int, body: bytes = b"", headers: dict | None = None) -> None:
        self.send_response(status)
        for k, v in {"Content-Length": str(len(body)), **(headers or {})}.items():
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(body)

    def do_POST(self) -> None:  # noqa: N802
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).calls.append(body)
        mode = type(self).mode
        text = [c for c in body["messages"][1]["content"] if c["type"] == "text"][0]["text"]
        arrows = int(m.group(1)) if (m := re.search(r"has (\d+) potential actions", text)) else 0
        if mode == "down":
            return self._send(503)
        if mode == "429":
            return self._send(429, headers={"Retry-After": "1000"})
        if mode == "trickle":
            self.send_response(200)
            self.send_header("Content-Length", str(TRICKLE_BYTES))
            self.end_headers()
            for _ in range(TRICKLE_BYTES):
                self.wfile.write(b" ")
                self.wfile.flush()
                time.sleep(TRICKLE_PAUSE_S)
            return None
        if mode == "huge":
            return self._send(200, _reply("x" * HUGE_BYTES))
        if mode == "out_of_range":
            return self._send(200, _reply("<think>t</think><answer>9</answer>"))
        if mode == "null":
            return self._send(200, _reply(None))
        return self._send(200, _reply(f"<think>open</think><answer>{1 if arrows > 1 else 0}</answer>"))


def _serve():
    handler = type("H", (Handler,), {"mode": "ok", "calls": []})
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, handler, f"http://127.0.0.1:{httpd.server_address[1]}/v1"


@pytest.fixture()
def teacher():
    httpd, handler, url = _serve()
    yield handler, url
    httpd.shutdown()


def _client(url: str, tmp_path: Path, sleeps: list | None = None, **kw) -> TeacherClient:
    budget = kw.pop("step_budget_s", 60.0)
    cfg = TeacherConfig(url=url, model="m", **{"timeout_s": 5.0, "retries": 0, "backoff_s": 0.0, **kw})
    sleep = sleeps.append if sleeps is not None else time.sleep
    return TeacherClient(cfg, ResponseCache(tmp_path / "cache.jsonl"), sleep=sleep, step_budget_s=budget)


# ---------------------------------------------------------------- 3. failed units
@pytest.mark.slow  # two real distill runs
def test_teacher_outage_fails_units_exit_1_and_resume_retries_them(teacher, tmp_path: Path) -> None:
    handler, url = teacher
    handler.mode = "down"
    args = ["data", "distill", "--teacher-url", url, "--model", "m", "--out", tmp_path / "sft", "--episodes", "4",
            "--retries", "0", "--quiet", *SMALL]
    res = cli(*args)
    line = assert_one_line_error(res, "failed unit", "--resume", code=1)
    assert "HTTP 503" in res.stderr and "3 failed unit(s), 1 unit(s) not run" in line and "3 units in a row" in line
    m = read_manifest(tmp_path / "sft")  # stopped after MAX_CONSECUTIVE_FAILED_UNITS, not after every unit
    assert m["status"] == "in_progress" and m["counts"]["units_failed"] == 3
    handler.mode = "ok"
    res = cli(*args, "--resume")
    assert res.returncode == 0, res.stderr
    m = read_manifest(tmp_path / "sft")
    assert m["status"] == "complete" and m["counts"]["units_failed"] == 0 and m["teacher_counts"]["requests"] > 0


@pytest.mark.slow  # two real generate runs
def test_generate_resume_retries_failed_units(tmp_path: Path) -> None:
    out = tmp_path / "rft"
    assert generate(out).returncode == 0
    reference = read_manifest(out)
    edit_manifest(out, lambda m: m["shards"][1]["unit_stats"][0].update(error="OSError: a transient failure"))
    res = generate(out, "--resume")
    assert res.returncode == 0, res.stderr
    again = read_manifest(out)
    assert again["counts"]["units_failed"] == 0 and again["last_run"]["units_run"] == 1
    assert [s["sha256"] for s in again["shards"]] == [s["sha256"] for s in reference["shards"]]


@pytest.mark.parametrize(("option", "value", "needle"), [
    ("--teacher-url", "ftp://host/v1", "not an http(s) URL"),
    ("--teacher-url", "http://", "not an http(s) URL"),
    ("--timeout", "inf", "--timeout"),
    ("--model", "", "--model is empty"),
    ("--cache", "DIR", "is a directory"),
])
def test_teacher_options_are_checked_up_front(tmp_path: Path, option: str, value: str, needle: str) -> None:
    options = {"--teacher-url": "http://127.0.0.1:9/v1", "--model": "m", "--timeout": "5",
               "--cache": str(tmp_path / "c.jsonl")}
    options[option] = str(tmp_path) if value == "DIR" else value
    args = ["data", "distill", *[x for kv in options.items() for x in kv], "--out", tmp_path / "sft",
            "--episodes", "1", "--quiet"]
    assert_one_line_error(invoke(*args), needle)
    assert not (tmp_path / "sft").exists()


# ---------------------------------------------------------------- 4. the cache
@pytest.mark.parametrize("bad", ["out_of_range", "null"])
def test_cache_keeps_only_valid_answers_keyed_by_url(teacher, tmp_path: Path, bad: str) -> None:
    handler, url = teacher
    handler.mode = bad
    broken = _client(url, tmp_path, malformed_retries=0)
    assert broken.ask("s", PROMPT, png(1), 3) is None and len(broken.cache) == 0
    handler.mode = "ok"
    good = _client(url, tmp_path)
    assert good.ask("s", PROMPT, png(1), 3).choice == 1 and len(good.cache) == 1
    httpd2, other, url2 = _serve()
    try:
        elsewhere = _client(url2, tmp_path)  # same cache file, another endpoint: no hit
        assert elsewhere.ask("s", PROMPT, png(1), 3).cached is False and len(other.calls) == 1
        assert _client(url, tmp_path).ask("s", PROMPT, png(1), 3).cached is True
    finally:
        httpd2.shutdown()


# ---------------------------------------------------------------- 8, 9, 12. bounds
def test_a_trickled_reply_is_cut_at_the_deadline(teacher, tmp_path: Path) -> None:
    handler, url = teacher
    handler.mode = "trickle"
    client = _client(url, tmp_path, timeout_s=0.5)
    t0 = time.monotonic()
    with pytest.raises(TeacherUnavailable, match="deadline"):
        client.ask("s", PROMPT, png(1), 3)
    assert time.monotonic() - t0 < 3 * 0.5 + 1.0 and client.counters.timeouts == 1


def test_backoff_is_capped_and_honours_retry_after(teacher, tmp_path: Path) -> None:
    handler, url = teacher
    handler.mode = "429"
    sleeps: list[float] = []
    with pytest.raises(TeacherUnavailable, match="HTTP 429"):
        _client(url, tmp_path, sleeps, retries=2).ask("s", PROMPT, png(1), 3)
    assert sleeps == [MAX_BACKOFF_S, MAX_BACKOFF_S]  # Retry-After: 1000, capped
    handler.mode = "down"
    sleeps.clear()
    with pytest.raises(TeacherUnavailable):
        _client(url, tmp_path, sleeps, retries=5, backoff_s=10.0).ask("s", PROMPT, png(1), 3)
    assert sleeps == [10.0, 20.0, MAX_BACKOFF_S, MAX_BACKOFF_S, MAX_BACKOFF_S]


def test_a_step_has_a_total_time_budget(teacher, tmp_path: Path) -> None:
    handler, url = teacher
    handler.mode = "down"
    client = _client(url, tmp_path, retries=20, backoff_s=0.2, timeout_s=0.5, step_budget_s=1.0)
    t0 = time.monotonic()
    with pytest.raises(TeacherUnavailable, match="budget"):
        client.ask("s", PROMPT, png(1), 3)
    assert time.monotonic() - t0 < 2.0 and client.counters.retries < 20


def test_a_huge_reply_is_refused_and_not_cached(teacher, tmp_path: Path) -> None:
    handler, url = teacher
    handler.mode = "huge"
    client = _client(url, tmp_path)
    with pytest.raises(TeacherUnavailable, match="exceeds"):
        client.ask("s", PROMPT, png(1), 3)
    assert client.counters.too_large == 1 and len(client.cache) == 0
    assert (tmp_path / "cache.jsonl").stat().st_size == 0
