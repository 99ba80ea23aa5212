"""Offline decision evaluation over a small Compass-Data RFT set: the oracle agrees with
every label, random does not, an invalid answer is counted, results are grouped by
category and certainty bucket, and the CLI writes the summary."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.generate import generate_dataset
from compassnav.data.writer import iter_samples
from compassnav.eval.config import EvalConfig
from compassnav.eval.decisions import certainty_bucket, evaluate_decisions, score_policy, summarize
from compassnav.policy import PolicyOutput
from compassnav.reward.functions import gap_aware_reward

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rft") / "data"
    gcfg = load_config(GenDataConfig, None, ["sim.camera.width=160", "sim.camera.height=120", "split=val",
                                             "backtracking.enabled=false", "sim.episodes.max_geodesic_m=6.0"])
    generate_dataset(gcfg, episodes=2, seed=0, out=out)
    return out


def test_oracle_agrees_and_random_does_not(dataset: Path, tmp_path: Path) -> None:
    samples = list(iter_samples(dataset))
    assert len(samples) >= 4
    oracle = evaluate_decisions(dataset, load_config(EvalConfig, None, ["policy=oracle"]), tmp_path / "o")
    o = oracle["overall"]
    assert o["samples"] == len(samples) and o["top1"] == 1.0 and o["regret_m"] == 0.0 and o["invalid_rate"] == 0.0
    expected = sum(gap_aware_reward(s.distances, s.optimal_id) for s in samples) / len(samples)
    assert o["reward"] == pytest.approx(expected)
    assert sum(v["samples"] for v in oracle["per_certainty"].values()) == len(samples)
    assert set(oracle["per_category"]) == {s.goal for s in samples}
    rnd = evaluate_decisions(dataset, load_config(EvalConfig, None, ["policy=random"]), tmp_path / "r")["overall"]
    assert rnd["top1"] < 1.0 and rnd["regret_m"] > 0.0 and rnd["reward"] < o["reward"]
    rows = [json.loads(x) for x in (tmp_path / "r" / "decisions.jsonl").read_text().splitlines()]
    assert len(rows) == len(samples) and all(r["regret_m"] >= 0.0 for r in rows if r["regret_m"] is not None)


def test_invalid_answers_are_counted(dataset: Path) -> None:
    class Garbage:
        name = "garbage"

        def begin_episode(self, episode_id: str) -> None:
            pass

        def act(self, inp) -> PolicyOutput:
            return PolicyOutput("no answer", None)

    rows = score_policy(Garbage(), iter_samples(dataset), limit=3)
    s = summarize(rows)
    assert (s["samples"], s["invalid_rate"], s["top1"], s["reward"], s["regret_samples"]) == (3, 1.0, 0.0, 0.0, 0)


def test_certainty_buckets() -> None:
    assert [certainty_bucket(g) for g in (0.0, 0.099, 0.1, 0.7, 1.0)] == ["[0, 0.1)", "[0, 0.1)", "[0.1, 0.5)",
                                                                          "[0.5, 1]", "[0.5, 1]"]


def test_cli(dataset: Path, tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "compassnav.cli.main", "eval", "decisions", str(dataset),
                          "--policy", "forward", "--out", str(tmp_path / "f")],
                         env={**os.environ, "PYTHONPATH": str(SRC)}, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "top-1" in out.stdout and json.loads((tmp_path / "f" / "decisions.json").read_text())["policy"] == "forward"


def test_bootstrap_interval_brackets_the_mean_and_is_reproducible() -> None:
    from compassnav.eval.decisions import bootstrap_ci

    values = [1.0] * 41 + [0.0] * 59  # top-1 0.41 over 100 decisions
    lo, hi = bootstrap_ci(values)
    assert lo < 0.41 < hi and 0.25 < lo and hi < 0.55  # about +-0.1 at n = 100
    assert bootstrap_ci(values) == [lo, hi]
    assert bootstrap_ci([1.0]) is None


def test_the_heuristic_rows_score_through_the_cli(tmp_path) -> None:
    import json

    from typer.testing import CliRunner

    from compassnav.cli.main import app
    from compassnav.train.toy import write_toy_rft_set

    data = write_toy_rft_set(tmp_path / "toy", samples=6, best=1)
    for policy in ("first", "longest"):
        res = CliRunner().invoke(app, ["eval", "decisions", str(data), "--policy", policy, "--out", str(tmp_path / policy)])
        assert res.exit_code == 0, res.output
        overall = json.loads((tmp_path / policy / "decisions.json").read_text())["overall"]
        assert overall["samples"] == 6 and len(overall["top1_ci95"]) == 2
    first = json.loads((tmp_path / "first" / "decisions.json").read_text())["overall"]
    assert first["top1"] == 1.0  # the toy set's optimum is id 1
