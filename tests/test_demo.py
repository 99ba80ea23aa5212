"""`compassnav demo` end to end on a small setting: every artefact it promises exists and
is what it says (the main job: Compass-Data with stats, exports and the reward analysis)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app

# habitat's benchmark view: under the authors' wide view (131 deg) most IIN goal images
# fail the 2% goal-coverage filter (issue 9 follow-up), and the demo samples one IIN episode
SMALL = ["--set", "sim.profile=habitat-objectnav", "--set", "sim.camera.width=160", "--set", "sim.camera.height=120"]


@pytest.mark.slow
def test_demo_writes_dataset_stats_exports_and_reward_analysis(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    args = ["demo", "--out", str(out), "--episodes", "2", "--workers", "1", "--no-study", *SMALL]  # the study: test_study
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    for task in ("objectnav", "iin"):
        manifest = json.loads((out / f"rft-{task}" / "manifest.json").read_text())
        assert manifest["status"] == "complete"
        assert manifest["counts"]["samples"] > 0
        assert manifest["counts"]["rollout_sr"] >= 0.5
    assert (out / "preview.png").stat().st_size > 10_000
    decisions = sorted((out / "decide").glob("step_*.png"))
    assert decisions and decisions[0].name == "step_000.png"
    assert (out / "stats" / "stats.md").read_text().count("|") > 10
    assert list((out / "export" / "compassnav-public").glob("*.parquet"))
    assert (out / "reward" / "figure4_reward_comparison.png").exists()
    assert "0.25" in (out / "reward" / "summary.md").read_text()
    # the training is scored on a held-out set from val houses, and the demo says so
    held = json.loads((out / "heldout-objectnav" / "manifest.json").read_text())
    assert held["config"]["split"] == "val" and held["counts"]["samples"] > 0
    scored = json.loads((out / "train" / "training_demo.json").read_text())["scored"]
    assert scored["set"] == "held-out" and scored["splits"] == ["val"] and len(scored["scene_ids"]) == 2
    assert all(s.startswith("procedural/val/") for s in scored["scene_ids"]) and scored["warnings"] == []
    assert scored["description"] == f"held-out: {scored['samples']} decisions from 2 val scenes"
    assert "held-out" in res.output  # the printed table names it (rich may wrap the line)
    # a rerun resumes: nothing is regenerated and the dataset is unchanged
    before = (out / "rft-objectnav" / "manifest.json").read_text()
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    after = json.loads((out / "rft-objectnav" / "manifest.json").read_text())
    assert after["shards"] == json.loads(before)["shards"]
