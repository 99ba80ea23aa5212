"""What SIGTERM tells the user depends on the command: runs that resume say how, the server
does not (it used to tell serve, relay and eval users to rerun generate/distill)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}
START_S = 90.0


def _cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_says_terminated_without_a_resume_hint() -> None:
    port = _free_port()
    proc = _cli("serve", "--port", str(port), "--log-level", "warning")
    deadline = time.monotonic() + START_S
    while True:
        try:
            httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1.0)
            break
        except httpx.TransportError:
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert "resume" not in err and "generate" not in err, err
    assert "Traceback" not in err


def test_eval_run_says_how_to_resume(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _cli("eval", "run", "--episodes", "20", "--out", str(out), "--no-progress",
                "--set", "sim.camera.width=160", "--set", "sim.camera.height=120")
    deadline = time.monotonic() + START_S
    while not (out / "config.json").exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip() == "error: terminated (SIGTERM); what was completed is kept: rerun with --resume to continue"
