"""Shared pieces of the reliability tests (issue 10): the real CLI in a subprocess, a small
generated dataset, and checks that an error is one line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

CLI = [sys.executable, "-m", "compassnav.cli.main"]
SMALL = ["-s", "sim.camera.width=160", "-s", "sim.camera.height=120", "-s", "units_per_shard=1", "--split", "val"]
ENV = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
CLI_TIMEOUT_S = 180


def cli(*args: str, timeout: float = CLI_TIMEOUT_S) -> subprocess.CompletedProcess:
    """Run ``compassnav ARGS`` as a real process."""
    return subprocess.run([*CLI, *map(str, args)], env=ENV, capture_output=True, text=True, timeout=timeout)


def popen(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *map(str, args)], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def generate(out: Path, *extra: str, episodes: int = 2) -> subprocess.CompletedProcess:
    return cli("data", "generate", "--out", out, "--episodes", episodes, "--quiet", *SMALL, *extra)


def assert_one_line_error(res, *needles: str, code: int = 2) -> str:
    """Exit ``code``, no traceback, one ``error:`` line on stderr holding every needle."""
    err = res.stderr if hasattr(res, "stderr") and res.stderr is not None else res.output
    assert res.returncode == code if hasattr(res, "returncode") else res.exit_code == code, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err[-3000:]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def copy_dataset(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def edit_manifest(data_dir: Path, edit) -> None:
    path = data_dir / "manifest.json"
    m = json.loads(path.read_text())
    edit(m)
    path.write_text(json.dumps(m))


class Invoked:
    """What :func:`invoke` returns: the fields of a CompletedProcess the tests read."""

    def __init__(self, result) -> None:
        self.returncode = result.exit_code
        self.stdout = result.stdout
        self.stderr = result.stderr
        exc = result.exception
        if exc is not None and not isinstance(exc, SystemExit):
            import traceback

            self.stderr += "".join(traceback.format_exception(exc))


def invoke(*args: str) -> Invoked:
    """Run ``compassnav ARGS`` in this process (the same code path as :func:`cli`, faster:
    no interpreter start and imports per call)."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    return Invoked(CliRunner().invoke(app, [str(a) for a in args]))
