"""Every consumer of a dataset reads it through the one verifying reader: a shard whose bytes
no longer match the manifest's sha256 is refused by ``train sft``, ``train rft`` and
``eval decisions`` in one line naming the shard (they used to train on it or score it)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.train.toy import write_toy_rft_set


@pytest.fixture(scope="module")
def tampered(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    data = write_toy_rft_set(tmp_path_factory.mktemp("toy") / "rft", samples=4, best=1)
    shard = data / json.loads((data / "manifest.json").read_text())["shards"][0]["file"]
    raw = bytearray(shard.read_bytes())
    raw[len(raw) // 2] ^= 0x01  # one bit inside the image bytes: still readable parquet
    shard.write_bytes(bytes(raw))
    return data, shard


@pytest.mark.parametrize("command", [
    ["train", "sft", "--model", "{model}", "--out", "{out}", "--set", "target=action-only"],
    ["train", "rft", "--model", "{model}", "--out", "{out}"],
    ["eval", "decisions", "--policy", "forward", "--out", "{out}"],
])
def test_a_tampered_shard_is_refused_naming_it(tmp_path: Path, tampered: tuple[Path, Path],
                                                command: list[str]) -> None:
    from compassnav.train.tiny import build_tiny_model

    data, shard = tampered
    model = build_tiny_model(tmp_path / "model", seed=0) if command[0] == "train" else None
    args = [a.format(model=model, out=tmp_path / "out") for a in command]
    args = [*args[:2], str(data), *args[2:]] if command[0] == "eval" else [*args, "--data", str(data)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2, res.output
    assert "does not match its sha256" in res.output and shard.name in res.output
    assert "Traceback" not in res.output
