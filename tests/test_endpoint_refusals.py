"""A model endpoint that refuses requests outright (HTTP 401 / 404: a wrong key, URL or
model name) is one line for ``eval run`` and a JSON 502 naming whose endpoint it is for the
server; it used to be a 132-line traceback and a 500 with a reset connection."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.serve.app import create_app
from compassnav.serve.config import ServeConfig
from test_serve_hostile import AUTH, BASE, TOKEN, Frames, err, new_session


@pytest.fixture(params=[401, 404])
def refusing(request: pytest.FixtureRequest) -> Iterator[str]:
    """A real HTTP endpoint on 127.0.0.1 that answers every chat request with ``status``."""
    status = request.param

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self) -> None:  # noqa: N802
            self.rfile.read(int(self.headers.get("content-length", "0")))
            body = json.dumps({"error": {"message": "invalid api key" if status == 401 else "model not found"}}).encode()
            self.send_response(status)
            self.send_header("content-type", "application/json")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args) -> None:
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def frames() -> Frames:
    return Frames()


def test_eval_run_says_it_in_one_line(tmp_path: Path, refusing: str) -> None:
    res = CliRunner().invoke(app, ["eval", "run", "--episodes", "1", "--policy", f"openai:{refusing}#m",
                                   "--stop", "never", "--out", str(tmp_path / "run"), "--no-progress",
                                   "--set", "sim.camera.width=160", "--set", "sim.camera.height=120"])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "refused the request" in lines[0] and "HTTP 40" in lines[0], res.output


@pytest.mark.parametrize(("role", "who"), [("policy", "the policy's"), ("stop", "the Stop Agent's")])
def test_the_server_answers_a_502_naming_whose_endpoint_refused(frames: Frames, refusing: str, role: str,
                                                                 who: str) -> None:
    data = {**BASE, "openai": {"retries": 0}, role: f"openai:{refusing}#m"}
    with TestClient(create_app(ServeConfig.model_validate(data), TOKEN), raise_server_exceptions=False) as c:
        sid = new_session(c)
        r = c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH)
        e = err(r, 502, "model_refused")
        assert e["message"].startswith(f"{who} model endpoint refused the request"), e
        assert refusing.split("//")[1] not in r.text  # the endpoint's address stays on the server
