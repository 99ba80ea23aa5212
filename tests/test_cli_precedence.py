"""The README's precedence for every command that takes a config: defaults < ``--config`` file
< options typed on the command line < ``--set``. ``eval run``, ``eval decisions`` and ``serve``
used to append their options' defaults after the file and ``--set``, so a file's
``split: test`` or ``policy: random`` was silently replaced by ``val`` / ``oracle`` / ``forward``."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
import yaml
from typer.testing import CliRunner

from compassnav.cli.main import app

SRC = Path(__file__).resolve().parents[1] / "src"
SMALL_EVAL = {"sim": {"camera": {"width": 160, "height": 120}},
              "artifacts": {"frames": False, "video": False, "trajectory_map": False}}


def _write(path: Path, cfg: dict) -> Path:
    path.write_text(yaml.safe_dump(cfg))
    return path


def _eval_run(tmp_path: Path, name: str, cfg_file: Path, *args: str) -> dict:
    out = tmp_path / name
    res = CliRunner().invoke(app, ["eval", "run", "--episodes", "1", "--no-progress", "--out", str(out),
                                   "--config", str(cfg_file), *args])
    assert res.exit_code == 0, res.output
    return json.loads((out / "config.json").read_text())


def test_eval_run_obeys_the_file_then_typed_options_then_set(tmp_path: Path) -> None:
    f = _write(tmp_path / "eval.yaml", {**SMALL_EVAL, "split": "test", "policy": "random", "stop": "never", "seed": 5})
    ran = _eval_run(tmp_path, "file", f)
    assert (ran["split"], ran["policy"], ran["stop"], ran["seed"]) == ("test", "random", "never", 5)
    ran = _eval_run(tmp_path, "typed", f, "--split", "val", "--policy", "forward")
    assert (ran["split"], ran["policy"], ran["stop"], ran["seed"]) == ("val", "forward", "never", 5)
    ran = _eval_run(tmp_path, "set", f, "--split", "val", "--set", "split=train")
    assert ran["split"] == "train"


def test_eval_decisions_obeys_the_files_policy(tmp_path: Path) -> None:
    from compassnav.train.toy import write_toy_rft_set

    data = write_toy_rft_set(tmp_path / "toy", samples=4, best=1)
    f = _write(tmp_path / "eval.yaml", {"policy": "random"})
    res = CliRunner().invoke(app, ["eval", "decisions", str(data), "--out", str(tmp_path / "d"), "--config", str(f)])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "d" / "decisions.json").read_text())["policy"] == "random"
    res = CliRunner().invoke(app, ["eval", "decisions", str(data), "--out", str(tmp_path / "e"), "--config", str(f),
                                   "--policy", "forward"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "e" / "decisions.json").read_text())["policy"] == "forward"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(("args", "expected"), [((), "random"), (("--policy", "forward"), "forward")])
def test_serve_obeys_the_files_policy(tmp_path: Path, args: tuple[str, ...], expected: str) -> None:
    f = _write(tmp_path / "serve.yaml", {"policy": "random"})
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", "serve", "--port", str(port),
                             "--log-level", "warning", "--config", str(f), *args],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                health = httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).json()
                break
            except httpx.TransportError:
                assert proc.poll() is None, proc.stderr.read().decode()
                assert time.monotonic() < deadline, "the server did not start"
                time.sleep(0.1)
        assert health["policy"] == expected
    finally:
        proc.terminate()
        proc.wait(timeout=30)
