"""Exports load the way their frameworks load them; stats and filters."""

from __future__ import annotations

import json
from pathlib import Path

import datasets
import numpy as np
import pytest

from compassnav.data.exports import FORMATS, ExportError, check_export, export
from compassnav.data.filters import (
    FilterConfig,
    GoalImageFilter,
    laplacian_variance,
    loop_check,
    mask_coverage,
)
from compassnav.data.stats import write_stats
from compassnav.data.writer import DatasetWriter
from compassnav.reward.distances import parse_distances
from compassnav.reward.functions import gap_aware_reward
from test_data_fixtures import make_unit


@pytest.fixture(scope="module")
def rft_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "rft"
    w = DatasetWriter(out, num_units=3, seed=0, config={"backtracking": {"certainty_threshold": 0.1, "distance_tolerance": 0.25}},
                      units_per_shard=2)
    for u in range(3):
        w.add(make_unit(u))
    w.close()
    return out


@pytest.mark.parametrize("fmt", FORMATS)
def test_export_loads_back(rft_dir: Path, tmp_path: Path, fmt: str) -> None:
    out = tmp_path / fmt
    report = export(rft_dir, fmt, out)
    assert report.rows == 9 == check_export(out, fmt)
    with pytest.raises(ExportError, match="not empty"):
        export(rft_dir, fmt, out)
    if fmt == "llamafactory":
        info = json.loads((out / "dataset_info.json").read_text())["compassnav"]
        rows = datasets.load_dataset("json", data_files=str(out / info["file_name"]), split="train")
        msgs = rows[0]["messages"]
        assert [m["role"] for m in msgs] == ["system", "user", "assistant"]
        assert msgs[1]["content"].count("<image>") == len(rows[0]["images"]) == 1
        assert msgs[2]["content"].startswith("<answer>")  # RFT data: the oracle's answer
    elif fmt == "easyr1":
        ds = datasets.load_dataset("parquet", data_files=str(out / "*.parquet"), split="train")
        row = ds[0]
        assert row["problem"].startswith("<image>") and len(row["images"]) == 1
        vec = parse_distances(row["answer"])
        answer = json.loads(row["answer"])["answer"]
        assert gap_aware_reward(vec, answer) == pytest.approx(max(gap_aware_reward(vec, i) for i in vec.ids))
    elif fmt == "verl":
        row = datasets.load_dataset("parquet", data_files=str(out / "*.parquet"), split="train")[0]
        assert row["prompt"][0]["role"] == "system" and row["reward_model"]["style"] == "rule"
        assert parse_distances(row["reward_model"]["ground_truth"]).ids[0] == 0
    elif fmt == "compassnav-public":
        ds = datasets.load_dataset("parquet", data_files=str(out / "train.parquet"), split="train")
        row = ds[0]
        assert row["image"].size == (32, 24) and row["history"] == ""
        assert "<image>" not in row["problem"] and row["num_candidates"] == 4
        assert list(row["action_to_goal_dis"]) == ["1", "2", "3", "4"] and row["solution"].startswith("<answer>")
    else:
        ds = datasets.load_dataset(str(out), split="train")
        assert ds[0]["image"].size == (32, 24) and len(ds[0]["distances"]) == ds[0]["num_candidates"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_export_without_datasets_still_checks(rft_dir: Path, tmp_path: Path, fmt: str, monkeypatch) -> None:
    """``datasets`` is not a core dependency: without it an export is written and checked
    structurally through pyarrow / json."""
    from compassnav.data import exports

    for module in (exports.common, *exports.WRITERS.values()):
        if hasattr(module, "hf_datasets"):
            monkeypatch.setattr(module, "hf_datasets", lambda: None)
    assert export(rft_dir, fmt, tmp_path / fmt).rows == 9


def _write_dataset(out: Path, units: list) -> Path:
    w = DatasetWriter(out, num_units=len(units), seed=0, config={}, units_per_shard=2)
    for u in units:
        w.add(u)
    w.close()
    return out


# distances indexed by candidate id (0 = turn around); None = unreachable
TURN_AROUND_BEST = [0.5, 2.0, 3.0]
NULL_TURN_AROUND = [None, 2.0, 3.0, 1.0, 4.0]
SIX_CANDIDATES = [5.0, 4.0, None, 2.5, 3.0, 6.0]


def test_public_export_struct_layout(tmp_path: Path) -> None:
    """Mixed candidate counts: one struct of keys "1".."6" for the file; each row fills
    "1".."n-1" with its arrows, "n" with the turn-around (null where unreachable) and
    pads above n with null. (The authors' loader and reward: test_public_export_in_the_authors_pipeline.)"""
    table = [TURN_AROUND_BEST, NULL_TURN_AROUND, SIX_CANDIDATES]
    data = _write_dataset(tmp_path / "mixed", [make_unit(u, steps=1, distances=d) for u, d in enumerate(table)])
    export(data, "compassnav-public", tmp_path / "pub")
    rows = datasets.load_dataset("parquet", data_files=str(tmp_path / "pub" / "train.parquet"), split="train")
    assert len(rows) == len(table)
    width = max(len(d) for d in table)
    for row, dist in zip(rows, table, strict=True):
        n = len(dist)
        stored = row["action_to_goal_dis"]
        assert list(stored) == [str(k) for k in range(1, width + 1)] and row["num_candidates"] == n
        assert [stored[str(k)] for k in range(1, n)] == dist[1:] and stored[str(n)] == dist[0]
        assert all(stored[str(k)] is None for k in range(n + 1, width + 1))
    assert rows[0]["solution"] == "<answer>0</answer>"  # the turn-around is the nearest there


def _public_row(distances: dict, solution: str, n: int) -> dict:
    import io

    from PIL import Image

    png = io.BytesIO()
    Image.new("RGB", (4, 3)).save(png, "png")
    return {"image": {"bytes": png.getvalue(), "path": "x.png"}, "problem": "go", "solution": solution,
            "action_to_goal_dis": distances, "history": "", "num_candidates": n}


PUBLIC_BAD_ROWS = {
    "null turn-around as solution": ({"1": 2.0, "2": 3.0, "3": 1.0, "4": None, "5": None}, "<answer>0</answer>", 4),
    "not the nearest": ({"1": 2.0, "2": 3.0, "3": 1.0}, "<answer>1</answer>", 3),
    "padding not null": ({"1": 2.0, "2": 3.0, "3": 1.0}, "<answer>0</answer>", 2),
    "problem with its own image tag": ({"1": 2.0, "2": 1.0}, "<answer>0</answer>", 2),
}


@pytest.mark.parametrize("case", PUBLIC_BAD_ROWS)
def test_public_check_rejects_bad_rows(tmp_path: Path, case: str) -> None:
    """A row the authors' reward would misread (or whose prompt gets two image slots)
    is refused by check_export."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from compassnav.data.exports import public

    distances, solution, n = PUBLIC_BAD_ROWS[case]
    row = _public_row(distances, solution, n)
    if "image tag" in case:
        row["problem"] = "<image>go"
    width = len(distances)
    table = pa.Table.from_pylist([row], schema=public.schema(width))
    pq.write_table(table, tmp_path / public.FILE)
    with pytest.raises(ExportError, match="not the nearest|must be null|<image> tags"):
        check_export(tmp_path, "compassnav-public")


# ---------------------------------------------------------------- the authors' pipeline
# Re-implemented (not copied) from linengcs/CompassNav at commit
# 1c8b24af52c57f6232404a9da1ed8cfb4dcb1510, the code they train CompassNav with:
# - train/verl/utils/dataset.py, RLHFDataset: a file path is read with
#   load_dataset(<its extension>, data_files=path, split); _build_messages renders
#   data.format_prompt with content=example[prompt_key], splits the result on "<image>"
#   and puts one {"type": "image"} before every piece after the first; __getitem__ pops
#   image_key (a single PIL image becomes [image]), then replaces action_to_goal_dis by
#   {k: v for k, v in it.items() if v is not None} and answer_key by "ground_truth";
# - train/examples/format_prompt/nav.jinja: "<image> {{ content | trim }}";
# - train/verl/workers/reward/function.py, BatchFunctionRewardManager: adds the row's
#   action_to_goal_dis to each reward input;
# - train/examples/reward_function/nav.py, hybrid_reward: answer 0 -> key len(mapping);
#   keys sorted as integers; 0 for a missing key; one key -> 1; all equal -> 1/n; else
#   softmax(-d/T) with T = 0.2 plus a bonus of 1.0 x clip((d2 - d1) / (|d1| + 1e-6)) for
#   the argmin, clipped to [0, 1].
AUTHORS_T, AUTHORS_BONUS, AUTHORS_EPS = 0.2, 1.0, 1e-6


def authors_load(path: Path, prompt_key: str = "problem", answer_key: str = "solution",
                 image_key: str = "image") -> list[tuple[list[dict], list, dict]]:
    """(user content list, images, example) per row, as RLHFDataset builds them."""
    from PIL.Image import Image as PILImage

    from compassnav.data.exports.public import render_authors_prompt

    out = []
    for example in datasets.load_dataset(path.suffix[1:], data_files=str(path), split="train"):
        prompt = render_authors_prompt(example[prompt_key])  # the nav.jinja template
        content = []
        for i, piece in enumerate(prompt.split("<image>")):
            if i != 0:
                content.append({"type": "image"})
            if piece:
                content.append({"type": "text", "text": piece})
        images = example.pop(image_key)
        if isinstance(images, PILImage):
            images = [images]
        raw = example.pop("action_to_goal_dis")
        example["action_to_goal_dis"] = {k: v for k, v in raw.items() if v is not None}
        example["ground_truth"] = example.pop(answer_key)
        out.append((content, images, example))
    return out


def authors_hybrid_reward(response: str, distances: dict) -> float:
    import math
    import re

    match = re.search(r"<answer>(\d+)</answer>", response, re.IGNORECASE)
    if not match:
        return 0.0
    arrow = int(match.group(1)) or len(distances)
    keys = sorted(distances, key=int)
    if str(arrow) not in keys:
        return 0.0
    d = [float(distances[k]) for k in keys]
    idx, n = keys.index(str(arrow)), len(d)
    if n <= 1:
        return 1.0
    if abs(max(d) - min(d)) < AUTHORS_EPS:
        return 1.0 / n
    weights = [math.exp(-(x - min(d)) / AUTHORS_T) for x in d]
    base = weights[idx] / sum(weights)
    order = sorted(range(n), key=d.__getitem__)
    certainty = max(0.0, min(1.0, (d[order[1]] - d[order[0]]) / (abs(d[order[0]]) + AUTHORS_EPS)))
    bonus = AUTHORS_BONUS * certainty if idx == order[0] else 0.0
    return max(0.0, min(1.0, base + bonus))


NULL_TURN_AROUND_LAST_BEST = [None, 3.0, 1.0]  # the nearest arrow is the last one left after loading


def test_public_export_in_the_authors_pipeline(tmp_path: Path) -> None:
    """The export loads unchanged in the authors' loader: one image slot per image, the
    distances iterate as a mapping with nulls dropped, and the exported solution gets
    the maximum reward from their reward and from compassnav's gap-aware reward."""
    from compassnav.data.exports.public import FILE, restore_turn_around

    table = [TURN_AROUND_BEST, NULL_TURN_AROUND, SIX_CANDIDATES, NULL_TURN_AROUND_LAST_BEST]
    data = _write_dataset(tmp_path / "mixed", [make_unit(u, steps=1, distances=d) for u, d in enumerate(table)])
    export(data, "compassnav-public", tmp_path / "pub")
    rows = authors_load(tmp_path / "pub" / FILE)
    assert len(rows) == len(table)
    for (content, images, example), dist in zip(rows, table, strict=True):
        assert [c["type"] for c in content].count("image") == len(images) == 1
        assert content[0] == {"type": "image"} and "<image>" not in content[1]["text"]
        mapping = example["action_to_goal_dis"]
        n = example["num_candidates"]
        reachable = {str(n if i == 0 else i): d for i, d in enumerate(dist) if d is not None}
        assert mapping == reachable and None not in mapping.values()
        solution = example["ground_truth"]
        answer = int(solution.removeprefix("<answer>").removesuffix("</answer>"))
        theirs = {k: authors_hybrid_reward(f"<answer>{k}</answer>", mapping) for k in mapping}
        assert authors_hybrid_reward(solution, mapping) == pytest.approx(max(theirs.values()))
        ours = parse_distances(restore_turn_around(mapping, n), zero_is_last_key=True)
        best = max(gap_aware_reward(ours, i) for i in ours.ids)
        assert gap_aware_reward(ours, answer) == pytest.approx(best) and best > 0
    # without num_candidates the last arrow of a row with a null turn-around reads as answer 0
    *_, (_, _, last) = rows
    assert gap_aware_reward(parse_distances(last["action_to_goal_dis"], zero_is_last_key=True), 2) == 0.0


@pytest.mark.parametrize("where", ["same", "inside", "parent"])
def test_export_refuses_to_overwrite_the_dataset(tmp_path: Path, where: str) -> None:
    data = _write_dataset(tmp_path / "ds" / "rft", [make_unit(0)])
    out = {"same": data, "inside": data / "export", "parent": data.parent}[where]
    before = sorted(p.name for p in data.iterdir())
    with pytest.raises(ExportError, match="overlaps the dataset"):
        export(data, "hf", out, overwrite=True)
    assert sorted(p.name for p in data.iterdir()) == before
    assert check_export(export(data, "hf", tmp_path / "ok").out, "hf") == 3


def test_export_out_is_a_file(rft_dir: Path, tmp_path: Path) -> None:
    target = tmp_path / "file.txt"
    target.write_text("x")
    for overwrite in (False, True):
        with pytest.raises(ExportError, match="not a directory"):
            export(rft_dir, "hf", target, overwrite=overwrite)
    assert target.read_text() == "x"


def test_cli_export_overlap_is_a_clear_error(rft_dir: Path) -> None:
    from typer.testing import CliRunner

    from compassnav.cli.data import app

    res = CliRunner().invoke(app, ["export", str(rft_dir), "--format", "hf", "--out", str(rft_dir), "--overwrite"])
    assert res.exit_code == 2 and "overlaps the dataset" in res.output
    assert (rft_dir / "manifest.json").is_file()


def test_sft_export_carries_teacher_text(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "sft", num_units=2, seed=0, config={}, kind="sft", units_per_shard=2)
    for u in range(2):
        w.add(make_unit(u, sft=True))
    w.close()
    export(tmp_path / "sft", "llamafactory", tmp_path / "lf")
    rows = json.loads((tmp_path / "lf" / "compassnav.json").read_text())
    assert len(rows) == 6 and rows[0]["messages"][2]["content"].startswith("<think>go</think><answer>")


def test_export_rejects_unknown_and_unfinished(rft_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ExportError, match="unknown export format"):
        export(rft_dir, "tfrecord", tmp_path / "x")
    w = DatasetWriter(tmp_path / "half", num_units=3, seed=0, config={}, units_per_shard=1)
    w.add(make_unit(0))
    with pytest.raises(ExportError, match="unfinished"):
        export(tmp_path / "half", "hf", tmp_path / "y")


def test_stats_writes_plots_and_table(rft_dir: Path, tmp_path: Path) -> None:
    st, files = write_stats(rft_dir, tmp_path / "stats")
    assert st.samples == 9 and st.episodes == 3 and st.samples_per_category == {"chair": 9}
    assert st.candidates_per_step == {4: 9}
    for name in ("categories.png", "certainty.png", "steps_per_trajectory.png", "candidates_per_step.png"):
        assert (tmp_path / "stats" / name).read_bytes()[:4] == b"\x89PNG"
    md = (tmp_path / "stats" / "stats.md").read_text()
    assert "| chair | 9 | 3 |" in md and "ambiguous points" in md


def test_goal_image_filter() -> None:
    cfg = FilterConfig()
    rng = np.random.default_rng(0)
    sharp = rng.integers(0, 255, (60, 80, 3)).astype(np.uint8)
    flat = np.full((60, 80, 3), 128, np.uint8)
    inst = np.zeros((60, 80), np.int32)
    inst[10:40, 10:50] = 7
    f = GoalImageFilter(cfg)
    assert mask_coverage(inst, (7,)) == pytest.approx(1200 / 4800)
    assert laplacian_variance(flat) == 0.0 and laplacian_variance(sharp) > 1000
    assert f.check(sharp, inst, (7,), "chair").keep
    assert f.check(flat, inst, (7,), "chair").reason == "goal_image_blur"
    assert f.check(sharp, inst, (8,), "chair").reason == "goal_image_coverage"
    with pytest.raises(FileNotFoundError, match="never downloaded"):
        GoalImageFilter(FilterConfig(clip_weights="/nonexistent/clip.pt"))


def test_loop_filter() -> None:
    cfg = FilterConfig(loop_cell_m=0.5, loop_max_visits=4, loop_max_stationary=3)
    line = np.stack([np.arange(10) * 1.0, np.zeros(10)], axis=1)
    assert loop_check(line, np.ones(10), cfg).keep
    circling = np.array([[0.1, 0.1], [0.2, 0.1], [3.0, 0.0], [0.1, 0.2], [0.2, 0.2]])
    assert loop_check(circling, np.ones(5), cfg).reason == "loop_repeated_cells"
    assert loop_check(line, np.array([1, 0, 0, 0, 1, 1, 1, 1, 1, 1.0]), cfg).reason == "loop_turning_in_place"


AMBIGUITY_CASES = [
    ([None, 2.0], 0.0, False),  # one reachable candidate: nothing to branch to, whatever g
    ([], 0.0, False),
    ([3.0, 2.0, 2.2], 0.9, True),  # a tie within the 0.25 m tolerance
    ([3.0, 2.0, 6.0], 0.05, True),  # certainty below 0.1
    ([3.0, 2.0, 6.0], 0.9, False),
]


@pytest.mark.parametrize(("distances", "g", "expected"), AMBIGUITY_CASES)
def test_ambiguity_with_the_paper_thresholds(distances: list, g: float, expected: bool) -> None:
    from compassnav.data.ambiguity import is_ambiguous
    from compassnav.data.config import BacktrackConfig

    bt = BacktrackConfig()
    assert is_ambiguous(distances, g, bt.certainty_threshold, bt.distance_tolerance) is expected


def test_stats_use_the_manifest_thresholds(tmp_path: Path) -> None:
    """The fixture samples have certainty 0.42 and no ties: ambiguous only where the
    run's recorded certainty threshold is above 0.42."""
    from compassnav.data.stats import compute_stats

    shares = {}
    for threshold in (0.1, 0.5):
        out = tmp_path / f"t{threshold}"
        cfg = {"backtracking": {"certainty_threshold": threshold, "distance_tolerance": 0.0}}
        w = DatasetWriter(out, num_units=2, seed=0, config=cfg, units_per_shard=2)
        w.add(make_unit(0))
        w.add(make_unit(1, steps=1, distances=[None, 2.0]))  # one reachable: never ambiguous
        w.close()
        shares[threshold] = compute_stats(out).ambiguous_share
    assert shares == {0.1: 0.0, 0.5: pytest.approx(3 / 4)}
