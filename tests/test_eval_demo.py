"""The evaluation demo hook (``make demo``): three policies, their reports, a comparison."""

from __future__ import annotations

from pathlib import Path

import pytest

from compassnav.eval.demo import DEMO_POLICIES, run_eval_demo


@pytest.mark.slow
def test_eval_demo(tmp_path: Path) -> None:
    summary = run_eval_demo(tmp_path / "eval", episodes=1)
    assert list(summary) == list(DEMO_POLICIES)
    assert all(Path(s["report"]).is_file() and s["episodes"] == 1 for s in summary.values())
    table = (tmp_path / "eval" / "comparison.md").read_text()
    assert all(f"| {p} |" in table for p in DEMO_POLICIES)
    assert table.splitlines()[0].startswith("Scored: 1 episode of the val split")  # which set it scored
    again = run_eval_demo(tmp_path / "eval", episodes=1)  # a rerun resumes: nothing is recomputed
    assert {p: s["sr"] for p, s in again.items()} == {p: s["sr"] for p, s in summary.items()}
