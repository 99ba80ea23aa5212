"""Held-out scoring: a trained checkpoint records its training data (dataset, split, scenes,
and its base model's), and ``train evaluate`` names the set it scored and warns when a
model was trained on its scenes (the README's recipe used to score SFT / RFT on their own
training set and say nothing)."""

from __future__ import annotations

import json
from pathlib import Path

import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.train.heldout import TRAINING_DATA, data_identity, read_training_record
from compassnav.train.toy import write_toy_rft_set

SFT = ["--set", "target=action-only", "--set", "lora.enabled=false", "--set", "max_steps=1",
       "--set", "per_device_train_batch_size=2", "--set", "gradient_accumulation_steps=1", "--set", "progress_bar=false"]
RFT = ["--set", "max_steps=1", "--set", "global_batch_size=2", "--set", "per_device_train_batch_size=10",
       "--set", "max_completion_length=4", "--set", "lora.enabled=false", "--set", "progress_bar=false"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    from compassnav.train.tiny import build_tiny_model

    root = tmp_path_factory.mktemp("heldout")
    train = write_toy_rft_set(root / "train", samples=6, scene_id="procedural/train/00002")
    held = write_toy_rft_set(root / "held", samples=4, seed=1, scene_id="procedural/val/00001")
    tiny = build_tiny_model(root / "tiny", seed=0)
    runner = CliRunner()
    res = runner.invoke(app, ["train", "sft", "--data", str(train), "--model", str(tiny), "--out", str(root / "sft"), *SFT])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["train", "rft", "--data", str(held), "--model", str(root / "sft" / "merged"),
                              "--out", str(root / "rft"), *RFT])
    assert res.exit_code == 0, res.output
    return {"train": train, "held": held, "tiny": tiny, "sft": root / "sft", "rft": root / "rft"}


def test_a_trained_checkpoint_records_its_training_data_and_its_lineage(runs: dict[str, Path]) -> None:
    for where in (runs["sft"], runs["sft"] / "merged"):
        record = read_training_record(where)
        assert record is not None and record.stage == "sft" and record.base is None
        assert record.data.scene_ids == ["procedural/train/00002"] and record.data.samples == 6
        assert record.data.splits == ["train"] and record.data.path == str(runs["train"].resolve())
    rft = read_training_record(runs["rft"] / "merged")
    assert rft is not None and rft.stage == "rft" and rft.base is not None and rft.base.stage == "sft"
    assert rft.scene_ids == ["procedural/train/00002", "procedural/val/00001"]  # SFT's scenes and its own
    assert read_training_record(runs["tiny"]) is None
    assert json.loads((runs["rft"] / TRAINING_DATA).read_text())["data"]["splits"] == ["val"]


def _evaluate(data: Path, *models: Path):
    args = ["train", "evaluate", "--data", str(data), "--max-new-tokens", "4"]
    for m in models:
        args += ["--model", str(m)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), res.stderr


def test_evaluate_on_the_training_scenes_warns_on_stderr_and_in_the_json(runs: dict[str, Path]) -> None:
    out, err = _evaluate(runs["train"], runs["tiny"], runs["sft"] / "merged")
    scored = out["scored"]
    assert scored["set"] == "training scenes" and scored["splits"] == ["train"] and scored["samples"] == 6
    assert scored["scene_ids"] == ["procedural/train/00002"]
    assert scored["shared_scenes"] == {"tiny": None, "sft/merged": ["procedural/train/00002"]}
    assert len(scored["warnings"]) == 1 and "sft/merged was trained on 1 of the 1 scored scenes" in scored["warnings"][0]
    assert "warning: sft/merged was trained on" in err and "scoring training scenes: 6 decisions from 1 train scene" in err
    assert set(out["models"]) == {"tiny", "sft/merged"} and out["models"]["tiny"]["samples"] == 6


def test_evaluate_on_other_scenes_says_held_out_and_warns_of_nothing(runs: dict[str, Path]) -> None:
    out, err = _evaluate(runs["held"], runs["sft"] / "merged")
    assert out["scored"]["set"] == "held-out" and out["scored"]["warnings"] == []
    assert out["scored"]["description"] == "held-out: 4 decisions from 1 val scene"
    assert "warning" not in err
    # RFT trained on the val set: the same data is not held-out for it (its lineage counts)
    out, err = _evaluate(runs["held"], runs["sft"] / "merged", runs["rft"] / "merged")
    assert out["scored"]["set"] == "training scenes" and out["scored"]["shared_scenes"]["sft/merged"] == []
    assert "warning: rft/merged was trained on" in err


def test_data_identity_counts_the_first_max_samples(tmp_path: Path) -> None:
    data = write_toy_rft_set(tmp_path / "d", samples=5, scene_id="procedural/test/00007")
    ident = data_identity(data, max_samples=3)
    assert (ident.samples, ident.scene_ids, ident.splits) == (3, ["procedural/test/00007"], ["test"])
    assert ident.describe() == "3 decisions from 1 test scene"


def test_sft_training_scenes_include_those_of_its_stop_samples(tmp_path: Path) -> None:
    """SFT trains on the first N decisions and the first N stop samples: the second can
    reach scenes the first does not, and those are training scenes too."""
    from compassnav.data.manifest import iter_stop_samples

    data = tmp_path / "gen"
    res = CliRunner().invoke(app, ["data", "generate", "--task", "objectnav", "--split", "val", "--episodes", "4",
                                   "--seed", "0", "--out", str(data), "--set", "sim.profile=habitat-objectnav",
                                   "--set", "sim.camera.width=160", "--set", "sim.camera.height=120",
                                   "--set", "episodes_per_scene=1"])
    assert res.exit_code == 0, res.output
    stops = [s.scene_id for s in iter_stop_samples(data)][:3]
    nav = data_identity(data, 3)
    both = data_identity(data, 3, with_stop=True)
    assert nav.samples == both.samples == 3
    assert set(both.scene_ids) == set(nav.scene_ids) | set(stops)
    # measured at GENERATOR_VERSION 0.5: the first 3 decisions are scene 0's, the first 3 stop
    # samples scenes 2's and 3's (scenes 0 and 1 end their episodes without seeing the goal)
    assert nav.scene_ids == ["procedural/val/00000"]
    assert both.scene_ids == ["procedural/val/00000", "procedural/val/00002", "procedural/val/00003"]
