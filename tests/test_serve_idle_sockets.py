"""Idle and slow sockets cannot deny service: a real `compassnav serve` process with 300
sockets held open (no token needed to open one) and a few sending their request head a byte
at a time still answers an authenticated step within a second, every refusal it makes is
JSON, and the idle sockets are closed once the header timeout passes. (280 idle sockets used
to make every request get uvicorn's plain-text 503.)"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from test_serve_hostile import AUTH, TOKEN, Frames

SRC = Path(__file__).resolve().parents[1] / "src"
IDLE_SOCKETS = 300
SLOW_SOCKETS = 10
HEADER_TIMEOUT_S = 2.0
BODY_TIMEOUT_S = 5.0
START_S = 60.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server() -> str:
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", "serve", "--port", str(port), "--token", TOKEN,
                             "--log-level", "warning", "--set", "sim.camera.res_factor=8",
                             "--set", f"limits.header_timeout_s={HEADER_TIMEOUT_S}",
                             "--set", f"limits.body_timeout_s={BODY_TIMEOUT_S}"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + START_S
    while True:
        try:
            httpx.get(f"{url}/healthz", timeout=1.0)
            break
        except httpx.TransportError:
            assert proc.poll() is None and time.monotonic() < deadline, "the server did not start"
            time.sleep(0.1)
    yield url
    proc.terminate()
    proc.wait(timeout=30)


def _closed_by_peer(s: socket.socket) -> bool:
    try:
        return s.recv(1) == b""
    except (ConnectionResetError, BrokenPipeError):
        return True
    except TimeoutError:
        return False


def test_idle_sockets_deny_no_one_and_are_closed_after_the_header_timeout(server: str) -> None:
    port = int(server.rsplit(":", 1)[1])
    frames = Frames()
    idle = [socket.create_connection(("127.0.0.1", port)) for _ in range(IDLE_SOCKETS)]
    slow = [socket.create_connection(("127.0.0.1", port)) for _ in range(SLOW_SOCKETS)]
    try:
        for s in slow:
            s.sendall(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\n")  # a head that never ends
        with httpx.Client(base_url=server, headers=AUTH, timeout=5.0) as client:
            t0 = time.monotonic()
            r = client.post("/v1/sessions", json={"goal": "chair"})
            assert r.status_code == 201, r.text
            step = client.post(f"/v1/sessions/{r.json()['session_id']}/step", files=frames.files())
            assert step.status_code == 200, step.text
            assert time.monotonic() - t0 < 1.0
            assert client.get("/nowhere").headers["content-type"].startswith("application/json")
        time.sleep(HEADER_TIMEOUT_S + 1.0)
        for s in idle + slow:
            s.settimeout(5.0)
        assert all(_closed_by_peer(s) for s in idle + slow)
    finally:
        for s in idle + slow:
            s.close()


def test_a_slow_body_is_dropped_after_the_body_timeout_not_held(server: str) -> None:
    port = int(server.rsplit(":", 1)[1])
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + TOKEN.encode()
                  + b"\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{")
        s.settimeout(HEADER_TIMEOUT_S + 0.5)
        assert not _closed_by_peer(s)  # the head is in: the body has its own, longer deadline
        s.settimeout(BODY_TIMEOUT_S)
        assert _closed_by_peer(s)
