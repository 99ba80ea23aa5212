"""`compassnav relay` / `compassnav sim-robot`: bad input is a one-line error, exit 2, before
anything starts (no ROS node, no socket, no simulator)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app


@pytest.mark.parametrize(("args", "message"), [
    (["relay", "--server", "http://127.0.0.1:9"], "--instruction"),
    (["relay", "--instruction", "find the chair", "--robot", "serial"], "unknown robot 'serial'"),
    (["relay", "--instruction", "find the chair", "--set", "motion.max_linear=fast"], "motion.max_linear"),
    (["relay", "--instruction", "find the chair", "--oracle-episode", "val"], "SPLIT:INDEX"),
    (["sim-robot", "--robot", "serial"], "unknown robot 'serial'"),
    (["sim-robot", "--set", "camera.res_factor=0"], "res_factor"),
])
def test_bad_input_is_a_one_line_error(args: list[str], message: str) -> None:
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("args", [["--policy", "local:/nonexistent"], ["--stop", "local:/nonexistent"]])
def test_serve_refuses_a_local_model_that_is_no_checkpoint_in_one_line(args: list[str]) -> None:
    result = CliRunner().invoke(app, ["serve", "--port", "0", *args])
    assert result.exit_code == 2, result.output
    assert "/nonexistent is not a checkpoint directory" in result.output
    assert "Traceback" not in result.output and len(result.output.splitlines()) == 1
