"""The OpenAI-compatible policy and Stop Agent against a real chat-completions server on
127.0.0.1: action and stop calls, masking fields as vLLM receives them, malformed answers,
timeouts, the response cache, and whole evaluation episodes driven by the endpoint."""

from __future__ import annotations

import base64
import json
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from compassnav.config import load_config
from compassnav.eval.config import EvalConfig
from compassnav.eval.run import run_eval
from compassnav.policy import Prompt
from compassnav.policy.openai import OpenAIConfig, OpenAIGenerator

SMALL = ["sim.camera.width=160", "sim.camera.height=120", "artifacts.video=false", "artifacts.trajectory_map=false"]
ANSWER_IDS = re.compile(r"<answer>\((.*)\)</answer>$")


class FakeVLM(BaseHTTPRequestHandler):
    """POST /v1/chat/completions like vLLM: reads the structured-outputs regex to learn the
    offered ids. ``script(kind, n, ids)`` -> reply text, "stall" or "503" (kind: "nav"/"stop")."""

    calls: list[dict] = []
    script = None
    lock = threading.Lock()

    def log_message(self, *args) -> None:
        pass

    def do_POST(self) -> None:  # noqa: N802
        assert self.path == "/v1/chat/completions"
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        parts = body["messages"][1]["content"]
        for p in parts[:-1]:
            head, data = p["image_url"]["url"].split(",", 1)
            assert head == "data:image/jpeg;base64" and base64.b64decode(data)[:3] == b"\xff\xd8\xff"
        assert parts[-1]["type"] == "text"
        kind = "stop" if "should stop" in body["messages"][0]["content"] else "nav"
        regex = body["structured_outputs"]["regex"] if "structured_outputs" in body else body.get("guided_regex")
        ids = [int(i) for i in ANSWER_IDS.search(regex).group(1).split("|")] if regex else []
        with self.lock:
            self.calls.append({"kind": kind, "ids": ids, "body": body})
            n = sum(c["kind"] == kind for c in self.calls)
        reply = type(self).script(kind, n, ids)
        if reply == "stall":
            time.sleep(1.0)
            reply = "<think>late</think><answer>0</answer>"
        if reply == "503":
            self.send_response(503)
            self.end_headers()
            return
        out = json.dumps({"id": "x", "object": "chat.completion", "model": body["model"],
                          "choices": [{"index": 0, "message": {"role": "assistant", "content": reply},
                                       "finish_reason": "stop"}]}).encode()
        try:
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(out)))
            self.end_headers()
            self.wfile.write(out)
        except BrokenPipeError:  # the client timed out on a stalled call
            pass


@pytest.fixture()
def server():
    FakeVLM.calls = []
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), FakeVLM)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    httpd.shutdown()


def _gen(url: str, tmp: Path, **kw) -> OpenAIGenerator:
    cfg = OpenAIConfig(url=url, model="nav-model", timeout_s=0.3, retries=1, backoff_s=0.0, **kw)
    return OpenAIGenerator(cfg, tmp / "cache.jsonl")


def test_request_shape_masking_and_cache(server: str, tmp_path: Path) -> None:
    FakeVLM.script = staticmethod(lambda kind, n, ids: f"<think>ok</think><answer>{ids[-1]}</answer>")
    gen = _gen(server, tmp_path)
    img = np.full((12, 16, 3), 128, np.uint8)
    assert gen.generate(Prompt("sys", "user"), [img, img], [0, 2, 3]) == "<think>ok</think><answer>3</answer>"
    body = FakeVLM.calls[0]["body"]
    assert body["model"] == "nav-model" and body["temperature"] == 0.0 and FakeVLM.calls[0]["ids"] == [0, 2, 3]
    assert [p["type"] for p in body["messages"][1]["content"]] == ["image_url", "image_url", "text"]
    assert gen.generate(Prompt("sys", "user"), [img, img], [0, 2, 3]) is not None
    assert len(FakeVLM.calls) == 1 and gen.stats()["cache_hits"] == 1  # same request: from the cache
    old = _gen(server, tmp_path / "b", masking="guided_regex")  # vLLM before structured_outputs
    assert old.generate(Prompt("s", "u"), [img], [1]) == "<think>ok</think><answer>1</answer>"
    assert FakeVLM.calls[-1]["ids"] == [1] and "structured_outputs" not in FakeVLM.calls[-1]["body"]
    none = _gen(server, tmp_path / "c", masking="none")  # a server without structured outputs
    body = none.body(Prompt("s", "u"), [img], [1])
    assert "structured_outputs" not in body and "guided_regex" not in body


def test_timeouts_and_5xx_are_retried_then_none(server: str, tmp_path: Path) -> None:
    FakeVLM.script = staticmethod(lambda kind, n, ids: "stall" if n == 1 else ("503" if n == 2 else "<think/><answer>1</answer>"))
    gen = _gen(server, tmp_path)
    img = np.zeros((8, 8, 3), np.uint8)
    assert gen.generate(Prompt("s", "u"), [img], [0, 1]) is None  # stall, then 503: out of retries
    c = gen.stats()
    assert c["timeouts"] == 1 and c["http_errors"] == 1 and c["gave_up"] == 1
    assert gen.generate(Prompt("s", "u2"), [img], [0, 1]) == "<think/><answer>1</answer>"


def _run(server: str, out: Path, extra: list[str]) -> dict:
    cfg = load_config(EvalConfig, None, [*SMALL, f"policy=openai:{server}#nav", f"stop=openai:{server}#stop",
                                         "openai.timeout_s=0.5", "openai.retries=0", "openai.backoff_s=0", "openai.cache=false",
                                         "history.kind=text", *extra])
    return run_eval(cfg, 2, out, progress=False)


def test_episodes_against_the_endpoint(server: str, tmp_path: Path) -> None:
    """Nav: a malformed answer at the 3rd call; stop: garbage once, then "1" from the 4th
    call on: the two-call protocol offers the default arrows once, then stops."""
    def script(kind: str, n: int, ids: list[int]) -> str:
        if kind == "stop":
            return "no idea" if n == 2 else f"<think>look</think> <answer>{1 if n >= 4 else 0}</answer>"
        return "I refuse" if n == 3 else f"<think>go</think><answer>{max(ids)}</answer>"

    FakeVLM.script = staticmethod(script)
    res = _run(server, tmp_path / "run", ["rules.concurrent_stop=true"])
    rows = [json.loads(line) for line in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]
    first = min(rows, key=lambda r: r["index"])
    assert first["end"] == "stopped" and first["decisions"] == 4 and first["stop_calls"] == 5
    assert first["default_arrow_steps"] == 1 and first["stop_unparsed"] == 1 and first["invalid"] == 1
    steps = [json.loads(line) for line in (tmp_path / "run" / first["files"]["steps"]).read_text().splitlines()]
    assert [s["stop"] for s in steps] == [False, False, False, True, True]
    assert steps[3]["default_arrows"] and [c["id"] for c in steps[3]["candidates"]] == [0, 1, 2, 3, 4]
    assert steps[2]["invalid"] and steps[2]["action"] == {"r": 0.2, "theta": 0.0}
    assert steps[1]["stop_parsed"] is False and steps[4]["response"] is None
    offered = [c for c in FakeVLM.calls if c["kind"] == "nav"]
    assert any(c["ids"] == [0, 1, 2, 3, 4] for c in offered)  # the default arrows, masked as offered
    stop_body = next(c for c in FakeVLM.calls if c["kind"] == "stop")["body"]
    assert stop_body["structured_outputs"]["regex"].endswith("<answer>(0|1)</answer>")
    assert res["outcomes"]["false_positive_stop"] + res["outcomes"]["success"] == 2
    assert res["overall"]["invalid_rate"] > 0


def test_an_endpoint_that_never_answers_is_counted_not_fatal(server: str, tmp_path: Path) -> None:
    FakeVLM.script = staticmethod(lambda kind, n, ids: "stall")
    res = _run(server, tmp_path / "run", ["rules.max_decisions=2"])
    assert res["outcomes"]["decision_cap"] == 2 and res["overall"]["invalid_rate"] == 1.0
    rows = [json.loads(line) for line in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]
    assert all(r["calls"]["policy"]["timeouts"] == 2 and r["stop_unparsed"] == 2 for r in rows)


def test_an_unreachable_endpoint_stops_the_run_with_one_line(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    src = Path(__file__).resolve().parents[1] / "src"
    sets = [x for s in SMALL for x in ("-s", s)]
    proc = subprocess.run([sys.executable, "-m", "compassnav.cli.main", "eval", "run", "--episodes", "1", "--no-progress",
                           "--policy", "openai:http://127.0.0.1:9/v1", "--stop", "never", "--out", str(tmp_path / "r"),
                           *sets, "-s", "openai.retries=0", "-s", "openai.max_failures_in_a_row=2"],
                          env={**os.environ, "PYTHONPATH": str(src)}, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "gave no answer to 2 requests in a row" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_frames_history_sends_the_previous_annotated_views(server: str, tmp_path: Path) -> None:
    FakeVLM.script = staticmethod(lambda kind, n, ids: f"<think>go</think><answer>{ids[-1]}</answer>")
    cfg = load_config(EvalConfig, None, [*SMALL, f"policy=openai:{server}", "stop=never", "history.kind=frames",
                                         "history.k=2", "rules.max_decisions=4", "openai.cache=false"])
    run_eval(cfg, 1, tmp_path / "run", progress=False)
    nav = [c["body"] for c in FakeVLM.calls if c["kind"] == "nav"]
    images = [sum(p["type"] == "image_url" for p in b["messages"][1]["content"]) for b in nav]
    assert images == [1, 2, 3, 3]
    assert "previous annotated views" in nav[-1]["messages"][1]["content"][-1]["text"]
