"""The learning study (``compassnav study``): its plan, its directory, its statistics, and
end to end on the real stack: the quick preset writes every table, a killed study resumes
to the same results, a failed job is reported and exits non-zero, a changed config refuses."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from compassnav.config import ConfigError
from compassnav.study import StudyDir, StudyDirError, build_plan, preset_config, write_report
from compassnav.study.config import StudyConfig
from compassnav.study.stats import over_seeds
from compassnav.study.store import write_json_atomic

CLI = [sys.executable, "-m", "compassnav.cli.main", "study"]
TABLE_TITLES = ("tab:ablation_sft", "tab:ablation_reward", "Offline, held-out decisions", "per certainty bucket",
                "Closed loop", "Training runs")
TINY_STUDY = [
    "seeds=[0]", "rows=[sft]", "offline_heuristics=[first]", "data.train_episodes=2", "data.heldout_episodes=2",
    "data.heldout_episodes_per_scene=2", "sft.max_steps=6", "sft.batch_size=4", "curves.points=1",
    "curves.samples=4", "online.episodes=1", "online.max_decisions=3", "online.stops=[oracle]",
    "online.heuristics=[forward]",
]
"""A study of a few jobs (data, one model, a 6-step SFT, evaluations) for the resume tests."""
VOLATILE = ("wall_s", "train_runtime_s")


# -- plan and config ---------------------------------------------------------------------------
def test_full_plan_holds_every_row_seed_and_evaluation_after_its_dependencies() -> None:
    cfg = preset_config("full")
    plan = build_plan(cfg)
    seen: set[str] = set()
    for job in plan:
        assert set(job.deps) <= seen, job.name  # each job after what it needs
        seen.add(job.name)
    assert len(seen) == len(plan)
    trained = {"base", "sft", "rft-scratch", "rft-sft", "rft-sft-binary", "rft-sft-minmax"}
    offline = {(j.row, j.seed) for j in plan if j.kind == "offline"}
    assert {(r, s) for r in trained for s in (0, 1, 2)} <= offline
    assert {("first", 0), ("longest", 0), ("forward", 0), ("random", 2)} <= offline
    online = {(j.row, j.seed, j.stop) for j in plan if j.kind == "online"}
    assert {(r, s, st) for r in trained | {"oracle", "random", "forward"} for s in (0, 1, 2)
            for st in ("learned", "oracle")} == online
    rft = {j.row: j for j in plan if j.kind == "train" and j.seed == 0}
    assert rft["rft-sft-binary"].model_job == "train/sft-s0" and rft["rft-sft-binary"].reward.kind == "binary"
    assert rft["rft-scratch"].model_job == "model/base-s0" and rft["rft-scratch"].reward.kind == "gap_aware"
    learned = next(j for j in plan if j.name == "online/rft-sft-s1-learned")
    assert learned.stop_job == "train/sft-s1" and "train/sft-s1" in learned.deps


def test_bonus_and_temperature_rows_and_config_errors(tmp_path: Path) -> None:
    cfg = preset_config("quick", None, ["bonus=[0.5]", "temperatures=[0.2]"])
    rows = {j.row: j.reward for j in build_plan(cfg) if j.kind == "train"}
    assert rows["rft-sft-B0.5"].beta_max == 0.5 and rows["rft-sft-T0.2"].tau == 0.2
    assert rows["rft-sft-B0.5"].overrides() == ["reward.kind=gap_aware", "reward.beta_max=0.5"]
    with pytest.raises(ConfigError, match="unknown study preset 'fast'"):
        preset_config("fast")
    with pytest.raises(ConfigError, match="seeds lists a value twice"):
        preset_config("quick", None, ["seeds=[1, 1]"])
    with pytest.raises(ConfigError, match="rft-sft starts from sft"):
        preset_config("quick", None, ["rows=[base, rft-sft]"])
    f = tmp_path / "study.yaml"
    f.write_text("sft:\n  max_steps: 7\n")  # a file over the preset, section by section
    cfg = preset_config("quick", f, ["rft.max_steps=3"])
    assert (cfg.sft.max_steps, cfg.sft.batch_size, cfg.rft.max_steps, cfg.seeds) == (7, 8, 3, [0, 1])


def test_study_dir_refuses_another_config_naming_the_keys(tmp_path: Path) -> None:
    sd = StudyDir(tmp_path / "s")
    sd.bind(preset_config("quick"))
    sd.bind(preset_config("quick"))  # the same config resumes
    with pytest.raises(StudyDirError, match=r"differs in rft\.max_steps, sft\.max_steps"):
        sd.bind(preset_config("quick", None, ["sft.max_steps=13", "rft.max_steps=5"]))
    other = tmp_path / "used"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(StudyDirError, match="not empty"):
        StudyDir(other).bind(preset_config("quick"))
    bad = sd.result_path("offline/first-s0")
    bad.parent.mkdir(parents=True)
    bad.write_text('{"trunc')
    with pytest.raises(StudyDirError, match="unreadable"):
        sd.results()


def test_atomic_result_write_replaces_whole_files(tmp_path: Path) -> None:
    path = tmp_path / "results" / "a.json"
    write_json_atomic(path, {"x": 1})
    write_json_atomic(path, {"x": 2})
    assert json.loads(path.read_text()) == {"x": 2}
    assert sorted(p.name for p in path.parent.iterdir()) == ["a.json"]  # no temp file left
    with pytest.raises(ValueError):
        write_json_atomic(path, {"x": float("nan")})
    assert json.loads(path.read_text()) == {"x": 2}


def test_figures_over_seeds_mean_spread_and_interval() -> None:
    rng = np.random.default_rng(0)
    seeds = [list(rng.binomial(1, p, 300).astype(float)) for p in (0.4, 0.5, 0.6)]
    fig = over_seeds(seeds)
    means = [np.mean(s) for s in seeds]
    assert fig.mean == pytest.approx(np.mean(means)) and fig.std == pytest.approx(np.std(means, ddof=1))
    assert fig.seeds == 3 and fig.items == 300
    lo, hi = fig.ci
    assert lo < fig.mean < hi and hi - lo > 0.1  # the seeds' spread widens it beyond one seed's +-0.055
    assert over_seeds(seeds) == fig  # seeded: the same interval every time
    one = over_seeds([seeds[0]])
    assert one.std == 0.0 and one.ci[1] - one.ci[0] == pytest.approx(0.11, abs=0.03)
    assert over_seeds([[], []]) is None
    assert "±" not in one.cell() and fig.cell().count("±") == 1


def test_report_of_an_empty_study_reads_pending(tmp_path: Path) -> None:
    cfg = preset_config("quick")
    StudyDir(tmp_path).bind(cfg)
    text = write_report(tmp_path).read_text()
    for title in TABLE_TITLES:
        assert title in text
    assert "| pending" in text and f"0 of {len(build_plan(cfg))} jobs" in text


# -- end to end --------------------------------------------------------------------------------
def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=900, **kw)


def _stable(results: dict) -> dict:
    return {name: {k: v for k, v in r.items() if k not in VOLATILE} for name, r in results.items()}


def test_a_pretrained_checkpoint_is_linked_for_every_seed_and_a_wrong_one_fails_before_any_job(tmp_path: Path) -> None:
    pytest.importorskip("transformers")
    from typer.testing import CliRunner

    from compassnav.cli.main import app
    from compassnav.study.jobs import checkpoint, run_job
    from compassnav.train.tiny import build_tiny_model

    pretrained = tmp_path / "pretrained"
    build_tiny_model(pretrained, 0, "tiny")
    cfg = preset_config("quick", overrides=[f"model.checkpoint={pretrained}", "sft.lora=true", "rft.lora=true"])
    sd = StudyDir(tmp_path / "study")
    sd.bind(cfg)
    models = [j for j in build_plan(cfg) if j.kind == "model"]
    assert len(models) == len(cfg.seeds)
    for job in models:
        result = run_job(job, cfg, sd)
        assert result["checkpoint"] == str(pretrained) and result["parameters"] > 100_000
        assert checkpoint(sd, job.name).resolve() == pretrained.resolve()
    assert run_job(models[0], cfg, sd)["parameters"] == result["parameters"]  # a rerun relinks
    assert (pretrained / "config.json").is_file()  # and never deletes the pretrained model

    out = tmp_path / "wrong"
    res = CliRunner().invoke(app, ["study", "run", "--preset", "quick", "--out", str(out),
                                   "--set", f"model.checkpoint={tmp_path / 'nothing'}"])
    assert res.exit_code != 0 and "model.checkpoint" in res.output and "does not exist" in res.output
    assert not (out / "results").exists()


@pytest.mark.slow
def test_quick_study_writes_every_table_and_resumes_without_redoing(tmp_path: Path) -> None:
    out = tmp_path / "quick"
    first = _run(["run", "--preset", "quick", "--out", str(out)])
    assert first.returncode == 0, first.stderr[-3000:]
    sd = StudyDir(out)
    cfg = sd.saved_config()
    assert cfg == preset_config("quick")
    plan = build_plan(cfg)
    results = sd.results()
    assert set(results) == {j.name for j in plan} and not sd.failures()
    text = (out / "report" / "study.md").read_text()
    for title in TABLE_TITLES:
        assert title in text
    assert "(0 failed)" in text  # the status line; and no table cell is pending or failed
    assert "| pending" not in text and "| failed" not in text
    assert (out / "report" / "curves.png").stat().st_size > 10_000
    assert "<table>" in (out / "report" / "index.html").read_text()
    # the figures are the results': the offline "first" row is always id 1
    first_row = results["offline/first-s0"]["decisions"]
    assert set(first_row["choice"]) == {1}
    assert results["offline/first-s0"]["overall"]["top1"] == pytest.approx(
        np.mean([c == o for c, o in zip(first_row["choice"], first_row["optimal_id"], strict=True)]))
    sft = results["train/sft-s0"]
    assert sft["loss"][0][1] > sft["loss"][-1][1] and sft["rows"]["stop_rows"] > 0
    assert results["online/oracle-s0-oracle"]["overall"]["sr"] == 1.0
    # rerun: nothing is redone, the same tables
    again = _run(["run", "--out", str(out)])
    assert again.returncode == 0 and "done in" not in again.stderr
    assert (out / "report" / "study.md").read_text() == text
    changed = _run(["run", "--out", str(out), "--preset", "quick", "--set", "sft.max_steps=13"])
    assert changed.returncode == 2 and "sft.max_steps" in changed.stderr
    status = _run(["status", str(out)])
    assert f"{len(plan)} of {len(plan)} done, 0 failed" in status.stdout


@pytest.mark.slow
def test_killed_study_resumes_to_the_uninterrupted_results(tmp_path: Path) -> None:
    args = [a for o in TINY_STUDY for a in ("--set", o)]
    whole = _run(["run", "--preset", "quick", "--out", str(tmp_path / "whole"), *args])
    assert whole.returncode == 0, whole.stderr[-3000:]
    out = tmp_path / "killed"
    proc = subprocess.Popen([*CLI, "run", "--preset", "quick", "--out", str(out), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 300
    while not (out / "work" / "runs" / "sft-s0" / "metrics.jsonl").exists():  # kill it while SFT trains
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    sd = StudyDir(out)
    assert not sd.has_result("train/sft-s0")
    done_before = set(sd.results())
    mtimes = {n: sd.result_path(n).stat().st_mtime_ns for n in done_before}
    resumed = _run(["run", "--out", str(out)])
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert {n: sd.result_path(n).stat().st_mtime_ns for n in done_before} == mtimes  # not redone
    assert _stable(sd.results()) == _stable(StudyDir(tmp_path / "whole").results())
    # results/ alone (another machine): a job that needs a missing artifact rebuilds it
    import shutil

    shutil.rmtree(out / "work")
    sd.result_path("offline/sft-s0").unlink()
    rebuilt = _run(["run", "--out", str(out)])
    assert rebuilt.returncode == 0 and "rebuilding train/sft-s0" in rebuilt.stderr
    assert _stable(sd.results()) == _stable(StudyDir(tmp_path / "whole").results())


@pytest.mark.slow
def test_a_failed_job_is_reported_its_dependants_wait_and_a_rerun_retries(tmp_path: Path) -> None:
    out = tmp_path / "s"
    args = [a for o in TINY_STUDY for a in ("--set", o)]
    cfg_args = ["run", "--preset", "quick", "--out", str(out), *args]
    StudyDir(out).bind(preset_config("quick", None, TINY_STUDY))
    (out / "work" / "data").mkdir(parents=True)
    (out / "work" / "data" / "heldout").write_text("a file where the held-out set goes")
    failed = _run(cfg_args)
    assert failed.returncode == 1
    assert "failed: data/heldout" in failed.stderr and "need a failed one" in failed.stderr
    sd = StudyDir(out)
    assert set(sd.failures()) == {"data/heldout"}
    assert sd.has_result("train/sft-s0") is False and sd.has_result("model/base-s0")
    assert "failed" in (out / "report" / "study.md").read_text()
    assert "Traceback" in sd.log_path("data/heldout").read_text()
    (out / "work" / "data" / "heldout").unlink()
    retried = _run(cfg_args)
    assert retried.returncode == 0, retried.stderr[-3000:]
    assert not sd.failures() and set(sd.results()) == {j.name for j in build_plan(StudyConfig.model_validate(
        json.loads((out / "study.json").read_text())))}


def test_status_and_report_take_the_study_as_an_argument_or_as_out(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    cfg = preset_config("quick")
    StudyDir(tmp_path).bind(cfg)
    runner = CliRunner()
    for args in ([str(tmp_path)], ["--out", str(tmp_path)]):
        res = runner.invoke(app, ["study", "status", *args])
        assert res.exit_code == 0 and f"0 of {len(build_plan(cfg))} done, 0 failed" in res.output
        res = runner.invoke(app, ["study", "report", *args])
        assert res.exit_code == 0 and (tmp_path / "report" / "study.md").is_file()
    res = runner.invoke(app, ["study", "status"])
    assert res.exit_code != 0 and "name the study directory once" in res.output
