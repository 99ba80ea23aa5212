"""Exported cluster configs as a new user copies them to a cluster: no path of the machine
that wrote them, EasyR1's ``val_files`` a held-out export (never the training set), and
LLaMA-Factory's warmup as ``warmup_ratio`` (a float ``warmup_steps`` fails in transformers
4.55-4.57, which LLaMA-Factory accepts)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.train.toy import write_toy_rft_set

CHECKOUT = Path(__file__).resolve().parents[1]
"""This checkout's root: an export must not name it (nor the run's own folders)."""
CONFIG_SUFFIXES = (".yaml", ".json", ".txt", ".jinja")


@pytest.fixture(scope="module")
def sets(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("sets")
    return {"train": write_toy_rft_set(root / "train", samples=4, scene_id="procedural/train/00000"),
            "val": write_toy_rft_set(root / "val", samples=3, seed=1, scene_id="procedural/val/00000"),
            "same": write_toy_rft_set(root / "same", samples=2, seed=2, scene_id="procedural/train/00000")}


def _export(out: Path, stack: str, data: Path, *extra: str):
    return CliRunner().invoke(app, ["train", "export-config", "--stack", stack, "--data", str(data),
                                    "--out", str(out), *extra])


def _strings(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _strings(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _strings(v)
    elif isinstance(obj, str):
        yield obj


def _config_files(out: Path) -> list[Path]:
    """The configs and notes: not the data (parquet, images, the sharegpt rows), nor the
    data exports' hidden markers (``.data.compassnav-export.json``: the export's own record
    of its source, which no framework reads)."""
    return [p for p in out.rglob("*") if p.suffix in CONFIG_SUFFIXES and p.is_file() and not p.name.startswith(".")
            and p.relative_to(out).parts[1:2] not in (("data",), ("val",))]


@pytest.mark.parametrize("stack", ["easyr1", "llamafactory"])
def test_exported_configs_name_no_path_of_this_machine(tmp_path: Path, sets: dict[str, Path], stack: str) -> None:
    out = tmp_path / "cluster"
    extra = ["--val-data", str(sets["val"])] if stack == "easyr1" else []
    res = _export(out, stack, sets["train"], *extra)
    assert res.exit_code == 0, res.output
    files = _config_files(out)
    names = {p.relative_to(out).as_posix() for p in files}
    assert {"trl/accelerate.yaml", "trl/ds_z2.json", f"{stack}/README.txt"} <= names
    for p in files:
        text = p.read_text()
        assert str(tmp_path) not in text and str(Path.cwd()) not in text and str(CHECKOUT) not in text, p
        if p.suffix in (".yaml", ".json"):
            loaded = yaml.safe_load(text)  # JSON is YAML
            absolute = [s for s in _strings(loaded) if s.startswith("/")]
            assert absolute == [], (p, absolute)
    acc = yaml.safe_load((out / "trl" / "accelerate.yaml").read_text())
    assert (out / acc["deepspeed_config"]["deepspeed_config_file"]).is_file()
    readme = (out / stack / "README.txt").read_text()
    assert "relative to the export directory" in readme and "cd <export directory>" in readme


def test_easyr1_validates_on_the_held_out_export_and_refuses_the_training_set(tmp_path: Path, sets: dict[str, Path]) -> None:
    from compassnav.data.exports import check_export

    res = _export(tmp_path / "a", "easyr1", sets["train"])  # no --val-data: refused, nothing written as if valid
    assert res.exit_code == 2 and "--val-data" in res.output and "never its own validation set" in res.output
    assert not (tmp_path / "a" / "easyr1" / "config.yaml").exists()
    res = _export(tmp_path / "b", "easyr1", sets["train"], "--val-data", str(sets["same"]))
    assert res.exit_code == 2 and "shares 1 scene(s) with --data (procedural/train/00000)" in res.output
    res = _export(tmp_path / "c", "easyr1", sets["train"], "--val-data", str(sets["val"]))
    assert res.exit_code == 0, res.output
    data = yaml.safe_load((tmp_path / "c" / "easyr1" / "config.yaml").read_text())["data"]
    assert (data["train_files"], data["val_files"]) == ("easyr1/data", "easyr1/val")
    assert check_export(tmp_path / "c" / data["train_files"], "easyr1") == 4
    assert check_export(tmp_path / "c" / data["val_files"], "easyr1") == 3
    res = _export(tmp_path / "d", "llamafactory", sets["train"], "--val-data", str(sets["val"]))
    assert res.exit_code == 2 and "no validation set" in res.output


def test_easyr1_reward_loads_from_its_relative_path_as_easyr1_loads_it(tmp_path: Path, sets: dict[str, Path],
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """EasyR1 imports ``reward_function`` from its file path (importlib), from the launch directory."""
    import pyarrow.parquet as pq

    res = _export(tmp_path, "easyr1", sets["train"], "--val-data", str(sets["val"]))
    assert res.exit_code == 0, res.output
    monkeypatch.chdir(tmp_path)
    reward = yaml.safe_load(Path("easyr1/config.yaml").read_text())["worker"]["reward"]
    file, name = reward["reward_function"].split(":")
    spec = importlib.util.spec_from_file_location("custom_reward_fn", file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rows = pq.read_table(sorted(Path("easyr1/data").glob("*.parquet"))[0], columns=["answer"]).to_pylist()
    optimal = json.loads(rows[0]["answer"])["answer"]
    assert optimal == 1  # the toy set's nearest candidate
    inputs = [{"response": f"<answer>{k}</answer>", "response_length": 4, "ground_truth": rows[0]["answer"]}
              for k in (optimal, 2)]
    scores = getattr(module, name)(inputs, **reward["reward_function_kwargs"])
    from compassnav.reward.adapters import config_from_kwargs
    from compassnav.reward.scoring import score_batch

    want = score_batch([i["response"] for i in inputs], [i["ground_truth"] for i in inputs],
                       config_from_kwargs(reward["reward_function_kwargs"]))
    assert [s["overall"] for s in scores] == pytest.approx([w.overall for w in want])
    assert scores[0]["accuracy"] > scores[1]["accuracy"]  # the nearest candidate beats a far one


def test_llamafactory_export_writes_warmup_ratio_not_a_float_warmup_steps(tmp_path: Path, sets: dict[str, Path]) -> None:
    res = _export(tmp_path, "llamafactory", sets["train"], "--set", "sft.warmup_ratio=0.05")
    assert res.exit_code == 0, res.output
    cfg = yaml.safe_load((tmp_path / "llamafactory" / "sft.yaml").read_text())
    assert cfg["warmup_ratio"] == 0.05 and "warmup_steps" not in cfg
    assert "rename warmup_ratio to warmup_steps" in (tmp_path / "llamafactory" / "README.txt").read_text()
