"""`compassnav reward score` and `compassnav reward analyze` through the CLI."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app

runner = CliRunner()


def test_score_prints_all_rewards() -> None:
    result = runner.invoke(
        app,
        ["reward", "score", "--distances", '{"1": 2.1, "2": 3.4, "0": null}',
         "--response", "<think>..</think><answer>2</answer>", "--set", "kind=minmax"],
    )
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["choice"] == 2 and out["well_formed"] is True and out["kind"] == "minmax"
    assert out["binary"] == 0.0 and out["minmax"] == 0.0
    assert abs(out["gap_aware"] - 0.0691384) < 1e-6  # exp(-2.6) / (1 + exp(-2.6))
    assert out["accuracy"] == out["minmax"] and abs(out["overall"] - 0.1) < 1e-12


def test_score_rejects_bad_distances() -> None:
    result = runner.invoke(app, ["reward", "score", "--distances", "{oops", "--response", "x"])
    assert result.exit_code == 2
    assert "not valid JSON" in result.output


@pytest.mark.parametrize(
    "distances",
    ["[" * 5000 + "]" * 5000, '{"distances": ' * 3000 + "[1.0]" + "}" * 3000],
    ids=["5000-deep array", "3000 nested wrappers"],
)
def test_score_rejects_deeply_nested_distances(distances: str) -> None:
    result = runner.invoke(app, ["reward", "score", "--distances", distances, "--response", "x"])
    assert result.exit_code == 2, result.output
    assert not isinstance(result.exception, RecursionError)
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "nested too deeply" in lines[0], result.output
    assert "Traceback" not in result.output


def test_analyze_writes_paper_figures(tmp_path) -> None:
    result = runner.invoke(app, ["reward", "analyze", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for name in ("figure4_reward_comparison.png", "gap_heatmaps.png", "summary.md"):
        assert (tmp_path / name).stat().st_size > 0
    rows = list(csv.DictReader((tmp_path / "figure4_reward_comparison.csv").open()))
    table = {(r["scenario"], r["rank"]): r for r in rows}
    assert round(float(table["decisive", "best"]["gap_aware"]), 2) == 1.00
    assert round(float(table["decisive", "second"]["gap_aware"]), 2) == 0.12
    for rank in ("best", "second", "worst"):
        row = table["indistinguishable", rank]
        assert round(float(row["gap_aware"]), 2) == 0.25
        assert float(row["minmax"]) == 1.0 and float(row["binary"]) == 1.0
    gaps = {}
    for r in csv.DictReader((tmp_path / "gap_heatmaps.csv").open()):
        gaps[r["scenario"], float(r["beta_max"]), float(r["tau"])] = float(r["gap"])
    # the paper's choice: strong gap when certain, moderate when not
    assert gaps["decisive", 1.0, 0.5] > 0.85
    assert 0.2 < gaps["ambiguous", 1.0, 0.5] < 0.4
    assert "[1.0, 2.0, 10.0]" in (tmp_path / "summary.md").read_text()
