"""Aggregates of per-episode lines: results.json's keys and values, the paper-layout tables."""

from __future__ import annotations

import pytest

from compassnav.eval.results import aggregate, markdown_table, paper_table


def row(i: int, cat: str, success: bool, spl: float, outcome: str, invalid: int = 0, decisions: int = 10) -> dict:
    return {"index": i, "category": cat, "success": success, "spl": spl, "soft_spl": spl / 2, "distance_to_goal": 0.5,
            "path_length": 5.0, "decisions": decisions, "primitive_steps": 50, "invalid": invalid, "stop_calls": 11,
            "outcome": outcome}


def test_aggregate_by_hand() -> None:
    rows = [row(0, "chair", True, 0.8, "success", invalid=2), row(1, "chair", False, 0.0, "false_positive_stop"),
            row(2, "bed", True, 0.5, "success"), row(3, "bed", False, 0.0, "budget_exhausted", decisions=30)]
    res = aggregate(rows, {"task": "objectnav", "policy": "p", "stop": "s", "split": "val"})
    o = res["overall"]
    assert (o["episodes"], o["sr"], o["spl"], o["soft_spl"]) == (4, 0.5, pytest.approx(1.3 / 4), pytest.approx(0.65 / 4))
    assert o["invalid_rate"] == pytest.approx(2 / 60) and o["decisions"] == 15.0
    assert res["per_category"]["chair"]["sr"] == 0.5 and res["per_category"]["bed"]["spl"] == 0.25
    assert res["outcomes"] == {"success": 2, "false_positive_stop": 1, "budget_exhausted": 1, "decision_cap": 0,
                               "gave_up": 0}
    md = markdown_table(res)
    assert "| p + s stop | 50.0 | 32.5 | 16.2 | 4 |" in md and "| chair | 50.0 | 40.0 | 20.0 | 2 |" in md


def test_paper_table_puts_tasks_side_by_side() -> None:
    on = aggregate([row(0, "chair", True, 0.6, "success")], {"task": "objectnav", "policy": "m", "stop": "s"})
    iin = aggregate([row(0, "bed", False, 0.0, "budget_exhausted")], {"task": "iin", "policy": "m", "stop": "s"})
    other = aggregate([row(0, "bed", True, 1.0, "success")], {"task": "objectnav", "policy": "o", "stop": "s"})
    lines = paper_table([on, iin, other]).splitlines()
    assert lines[2] == "| m + s stop | 100.0 | 60.0 | 1 | 0.0 | 0.0 | 1 |"
    assert lines[3] == "| o + s stop | 100.0 | 100.0 | 1 | - | - | - |"


def test_store_resumes_cuts_a_torn_line_and_reports_a_full_disk(tmp_path, monkeypatch) -> None:
    import errno
    import json
    import os

    from compassnav.eval import store as store_mod
    from compassnav.eval.store import EpisodeStore, RunDirError

    s = EpisodeStore(tmp_path, {"a": 1, "episodes": 3}, resume=False)
    s.append({"index": 1, "v": "x"})
    s.append({"index": 0, "v": "y"})
    with open(tmp_path / "episodes.jsonl", "ab") as fh:
        fh.write(b'{"index": 2, "v"')  # killed mid-write
    again = EpisodeStore(tmp_path, {"a": 1, "episodes": 5}, resume=True)  # more episodes: allowed
    assert again.done() == {0, 1} and [r["v"] for r in again.ordered()] == ["y", "x"]
    assert (tmp_path / "episodes.jsonl").read_bytes().endswith(b"}\n")
    with pytest.raises(RunDirError, match="a: 1 -> 2"):
        EpisodeStore(tmp_path, {"a": 2, "episodes": 5}, resume=True)

    def full(fd, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(store_mod.os, "write", full)
    with pytest.raises(OSError, match="No space left"):
        again.append({"index": 2, "v": "z"})
    monkeypatch.undo()
    lines = [json.loads(x) for x in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert [r["index"] for r in lines] == [1, 0]  # what was written is kept
