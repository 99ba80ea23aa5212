"""Teacher distillation against a real chat-completions server on 127.0.0.1."""

from __future__ import annotations

import base64
import json
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig, TeacherConfig
from compassnav.data.distill import distill_dataset
from compassnav.data.teacher import TeacherClient
from compassnav.data.writer import iter_samples, read_manifest
from compassnav.endpoint import NoReply as TeacherUnavailable
from compassnav.endpoint import ResponseCache

# habitat's benchmark view: the distill test needs a first-arrow teacher to fail some episodes,
# which it does there (under the authors' wide view it succeeded in all four)
SMALL = ["sim.profile=habitat-objectnav", "sim.camera.width=160", "sim.camera.height=120", "split=val", "units_per_shard=2",
         "sim.episodes.min_geodesic_m=1.0", "sim.episodes.max_geodesic_m=5.0"]


class FakeTeacher(BaseHTTPRequestHandler):
    """Speaks POST /v1/chat/completions. Answers the first arrow (or 0) in the required
    format; on request (``faults``: call number -> fault, 0 = every call) a call gets a
    garbage answer, a 503, a stall, or a body that is not JSON."""

    calls: list[dict] = []
    faults: dict[str, int] = {}
    lock = threading.Lock()

    def log_message(self, *args) -> None:  # quiet
        pass

    def do_POST(self) -> None:  # noqa: N802
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        assert self.path == "/v1/chat/completions"
        user = body["messages"][1]["content"]
        image = [c for c in user if c["type"] == "image_url"][0]["image_url"]["url"]
        head, payload = image.split(",", 1)
        magic = {"data:image/png;base64": b"\x89PNG", "data:image/jpeg;base64": b"\xff\xd8\xff"}
        assert head in magic and base64.b64decode(payload).startswith(magic[head]), head  # mime matches bytes
        text = [c for c in user if c["type"] == "text"][0]["text"]
        arrows = int(re.search(r"has (\d+) potential actions", text).group(1))
        with self.lock:
            self.calls.append(body)
            n = len(self.calls)
            fault = self.faults.get(n, self.faults.get(0))  # key 0: every call
        if fault == "stall":
            time.sleep(1.5)
        if fault == "503":
            self.send_response(503)
            self.end_headers()
            return
        if fault == "badjson":  # HTTP 200 whose body is no chat completion
            out = b"<html>proxy error</html>"
            self.send_response(200)
            self.send_header("Content-Length", str(len(out)))
            self.end_headers()
            self.wfile.write(out)
            return
        content = "I am not sure." if fault == "garbage" else f"<think>arrow 1 looks open</think><answer>{1 if arrows else 0}</answer>"
        out = json.dumps({"id": f"c{n}", "object": "chat.completion", "model": body["model"],
                          "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(out)))
        self.end_headers()
        self.wfile.write(out)


@pytest.fixture()
def server():
    FakeTeacher.calls = []
    FakeTeacher.faults = {}
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), FakeTeacher)
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    httpd.shutdown()


def test_client_retries_and_counts(server: str, tmp_path: Path) -> None:
    from test_data_fixtures import png

    FakeTeacher.faults = {2: "503", 4: "garbage", 6: "stall"}
    cfg = TeacherConfig(url=server, model="m", timeout_s=0.5, retries=2, backoff_s=0.0, malformed_retries=2)
    client = TeacherClient(cfg, ResponseCache(tmp_path / "cache.jsonl"), sleep=lambda s: None)
    replies = [client.ask("sys", "Current observation has 3 potential actions", png(i), 4) for i in range(6)]
    assert all(r is not None and r.choice == 1 for r in replies)
    c = client.counters
    assert c.http_errors >= 1 and c.malformed >= 1 and c.timeouts >= 1 and c.retries >= 2 and c.gave_up == 0
    n_calls = len(FakeTeacher.calls)
    again = TeacherClient(cfg, ResponseCache(tmp_path / "cache.jsonl"))  # rerun: all from the cache
    assert [again.ask("sys", "Current observation has 3 potential actions", png(i), 4).text for i in range(6)] == [r.text for r in replies]
    assert len(FakeTeacher.calls) == n_calls and again.counters.requests == 0
    bad = TeacherClient(cfg.model_copy(update={"malformed_retries": 0}), ResponseCache(tmp_path / "c2.jsonl"))
    FakeTeacher.faults = {0: "garbage"}
    assert bad.ask("s", "has 2 potential actions", png(99), 3) is None and bad.counters.malformed == 1


def test_cache_recovers_from_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "cache.jsonl"
    cache = ResponseCache(path)
    cache.put("a", "<answer>1</answer>")
    cache.put("b", "line\u2028separator")  # a text splitlines() would cut in two
    with open(path, "a", encoding="utf-8") as fh:
        fh.write('{"key": "c", "te')  # killed mid-write
    resumed = ResponseCache(path)
    assert len(resumed) == 2 and resumed.get("b") == "line\u2028separator" and resumed.get("c") is None
    resumed.put("d", "<answer>2</answer>")
    again = ResponseCache(path)
    assert {k: again.get(k) for k in "abd"} == {"a": "<answer>1</answer>", "b": "line\u2028separator", "d": "<answer>2</answer>"}
    assert all(json.loads(line) for line in path.read_text(encoding="utf-8").split("\n")[:-1])


def test_cache_keeps_a_complete_record_missing_its_newline(tmp_path: Path) -> None:
    path = tmp_path / "cache.jsonl"
    path.write_text(json.dumps({"key": "a", "text": "t"}), encoding="utf-8")
    ResponseCache(path).put("b", "u")
    again = ResponseCache(path)
    assert again.get("a") == "t" and again.get("b") == "u"


def test_unparseable_body_is_retried_counted_once_and_not_cached(server: str, tmp_path: Path) -> None:
    from test_data_fixtures import png

    cfg = TeacherConfig(url=server, model="m", timeout_s=5, retries=1, backoff_s=0.0, malformed_retries=0)
    FakeTeacher.faults = {1: "badjson"}
    cache = ResponseCache(tmp_path / "c.jsonl")
    client = TeacherClient(cfg, cache, sleep=lambda s: None)
    reply = client.ask("s", "has 2 potential actions", png(1), 3)
    assert reply is not None and reply.choice == 1
    c = client.counters
    assert (c.bad_bodies, c.malformed, c.retries, c.gave_up, len(cache)) == (1, 0, 1, 0, 1)
    FakeTeacher.faults = {0: "badjson"}  # never a usable body: give up (a failed step), cache nothing
    with pytest.raises(TeacherUnavailable, match="not a chat completion"):
        client.ask("s", "has 2 potential actions", png(2), 3)
    assert (c.bad_bodies, c.malformed, c.gave_up, len(cache)) == (1 + cfg.retries + 1, 0, 1, 1)
    assert len(ResponseCache(tmp_path / "c.jsonl")) == 1


def test_unreachable_teacher_is_counted(tmp_path: Path) -> None:
    from test_data_fixtures import png

    cfg = TeacherConfig(url="http://127.0.0.1:9/v1", model="m", timeout_s=0.2, retries=1, backoff_s=0.0)
    client = TeacherClient(cfg, ResponseCache(tmp_path / "c.jsonl"), sleep=lambda s: None)
    with pytest.raises(TeacherUnavailable, match="Connection refused|ConnectError"):
        client.ask("s", "u", png(1), 3)
    assert client.counters.gave_up == 1 and client.counters.http_errors == 2


@pytest.mark.slow
def test_distill_keeps_only_successful_episodes_and_resumes(server: str, tmp_path: Path) -> None:
    cfg = load_config(GenDataConfig, None, SMALL)
    tcfg = TeacherConfig(url=server, model="fake-qvq", timeout_s=5, retries=1, backoff_s=0.0)
    m = distill_dataset(cfg, tcfg, episodes=4, seed=1, out=tmp_path / "sft", cache_path=tmp_path / "cache.jsonl")
    stats = [s for sh in m["shards"] for s in sh["unit_stats"]]
    ok = {s["episode_id"] for s in stats if s["success"]}
    assert m["kind"] == "sft" and m["status"] == "complete" and ok and len(ok) < 4
    samples = list(iter_samples(tmp_path / "sft"))
    assert samples and {s.episode_id for s in samples} == ok
    assert all(s.response.startswith("<think>") and s.teacher_model == "fake-qvq" for s in samples)
    assert m["counts"]["samples"] == len(samples) == sum(s["samples"] for s in stats)
    n_calls = len(FakeTeacher.calls)
    # a rerun into a fresh directory answers every request from the cache
    m2 = distill_dataset(cfg, tcfg, episodes=4, seed=1, out=tmp_path / "sft2", cache_path=tmp_path / "cache.jsonl")
    assert len(FakeTeacher.calls) == n_calls and m2["teacher_counts"]["cache_hits"] >= len(samples)
    assert read_manifest(tmp_path / "sft2")["counts"] == m["counts"]


# ---------------------------------------------------------------- bad input, per-episode failures
def _distill_cli(tmp_path: Path, *extra: str):
    from typer.testing import CliRunner

    from compassnav.cli.data import app

    args = ["distill", "--teacher-url", "http://127.0.0.1:9/v1", "--model", "m", "--out", str(tmp_path / "sft"),
            "--episodes", "1", "--quiet", *extra]
    return CliRunner().invoke(app, args)


@pytest.mark.parametrize(("option", "value"), [("--timeout", "0"), ("--retries", "50")])
def test_distill_cli_bad_option_is_one_line(tmp_path: Path, option: str, value: str) -> None:
    res = _distill_cli(tmp_path, option, value)
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}:") and "Traceback" not in res.output


def test_distill_cli_teacher_refusal_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import compassnav.data.distill as distill
    from compassnav.endpoint import EndpointRefused

    def refuse(*args, **kwargs):
        raise EndpointRefused("teacher answered HTTP 404: model 'm' not found")

    monkeypatch.setattr(distill, "distill_dataset", refuse)
    res = _distill_cli(tmp_path)
    assert res.exit_code == 2 and "HTTP 404" in res.output and "Traceback" not in res.output


class _Runner:
    def episode(self, unit: int):
        return f"episode {unit}"


def _agent_failing_with(exc: Exception):
    from compassnav.data.distill import DistillAgent

    agent = object.__new__(DistillAgent)  # run_unit needs no simulator when the episode fails

    def fail(ep, unit):
        raise exc

    agent.run_teacher_episode = fail
    return agent


def test_distill_episode_failure_propagates_and_only_declared_skips_are_counted() -> None:
    from compassnav.data.parallel import UnitSkipped

    with pytest.raises(RuntimeError, match="navgrid exploded"):  # a bug is never hidden as a skip
        _agent_failing_with(RuntimeError("navgrid exploded")).run_unit(_Runner(), 3)

    class _Skipping:
        def episode(self, unit: int):
            raise UnitSkipped("scene 7: no goal reachable")

    result = _agent_failing_with(RuntimeError("unused")).run_unit(_Skipping(), 3)
    assert result.samples == [] and result.stats.error is None and result.stats.skipped == "scene 7: no goal reachable"


def test_distill_teacher_refusal_stops_the_run() -> None:
    from compassnav.endpoint import EndpointRefused as TeacherError

    with pytest.raises(TeacherError):
        _agent_failing_with(TeacherError("HTTP 401")).run_unit(_Runner(), 0)
