"""A config file nested 20000 levels deep is one line and exit 2 for every command that reads
a config (it used to be a RecursionError with a 1004-line traceback)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.config import MAX_CONFIG_DEPTH, ConfigError, load_config
from compassnav.eval.config import EvalConfig

DEPTH = 20_000
BLOCK_DEPTH = 1_000
"""Block style indents each level: 1000 levels (500 KB) stay under the file size limit."""


@pytest.fixture(params=["flow", "block"])
def deep(tmp_path: Path, request: pytest.FixtureRequest) -> Path:
    path = tmp_path / f"deep-{request.param}.yaml"
    if request.param == "flow":
        path.write_text("split: " + "[" * DEPTH + "]" * DEPTH + "\n")
    else:
        path.write_text("".join(" " * i + "a:\n" for i in range(BLOCK_DEPTH)) + " " * BLOCK_DEPTH + "a: 1\n")
    return path


@pytest.mark.parametrize("command", [
    ["eval", "run", "--out", "{tmp}/run"],
    ["eval", "decisions", "{tmp}", "--out", "{tmp}/d"],
    ["train", "sft", "--data", "{tmp}", "--model", "{tmp}", "--out", "{tmp}/sft"],
    ["train", "rft", "--data", "{tmp}", "--model", "{tmp}", "--out", "{tmp}/rft"],
    ["serve"],
    ["data", "generate", "--out", "{tmp}/data"],
])
def test_a_deep_config_is_one_line(tmp_path: Path, deep: Path, command: list[str]) -> None:
    args = [a.format(tmp=tmp_path) for a in command]
    res = CliRunner().invoke(app, [*args, "--config", str(deep)])
    assert res.exit_code == 2, res.output
    assert f"nested deeper than {MAX_CONFIG_DEPTH} levels" in res.output and deep.name in res.output
    assert "Traceback" not in res.output and len(res.output.splitlines()) == 1


def test_nesting_up_to_the_limit_is_read(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("split: " + "[" * (MAX_CONFIG_DEPTH - 1) + "]" * (MAX_CONFIG_DEPTH - 1) + "\n")
    with pytest.raises(ConfigError, match="split"):  # read, then refused by the model as a bad value
        load_config(EvalConfig, path)
