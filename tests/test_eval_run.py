"""Evaluation runs over val episodes: the oracle policy with the oracle stop succeeds, the
baselines do not; 1 worker, 2 workers and Ray give the same per-episode results; a killed
run resumes to the uninterrupted result; bad input ends in one-line errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from compassnav.config import load_config
from compassnav.eval.config import EvalConfig
from compassnav.eval.episode import TIMING_KEYS
from compassnav.eval.run import run_eval
from compassnav.eval.store import LINE_DIGEST, RunDirError

SMALL = ["sim.camera.width=160", "sim.camera.height=120", "artifacts.frames=false", "artifacts.video=false",
         "artifacts.trajectory_map=false"]
ORACLE_EPISODES = 20
SRC = Path(__file__).resolve().parents[1] / "src"


def cfg(*extra: str) -> EvalConfig:
    return load_config(EvalConfig, None, [*SMALL, *extra])


def lines(run: Path) -> list[dict]:
    rows = [json.loads(x) for x in (run / "episodes.jsonl").read_text().splitlines()]
    return sorted(({k: v for k, v in r.items() if k not in (*TIMING_KEYS, LINE_DIGEST)} for r in rows),
                  key=lambda r: r["index"])


@pytest.fixture(scope="module")
def oracle_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("oracle") / "run"
    return out, run_eval(cfg(), ORACLE_EPISODES, out, progress=False)


@pytest.mark.slow
def test_oracle_with_oracle_stop_succeeds_on_val(oracle_run: tuple[Path, dict]) -> None:
    out, res = oracle_run
    o = res["overall"]
    assert o["episodes"] == ORACLE_EPISODES and o["sr"] >= 0.95 and 0.0 < o["spl"] <= 1.0 and o["soft_spl"] > 0.0
    assert sum(res["outcomes"].values()) == ORACLE_EPISODES and res["config"]["policy"] == "oracle"
    assert sum(s["episodes"] for s in res["per_category"].values()) == ORACLE_EPISODES
    saved = json.loads((out / "results.json").read_text())
    assert saved["overall"] == o and "| oracle + oracle stop |" in (out / "results.md").read_text()


@pytest.mark.slow
def test_random_and_forward_are_clearly_below(oracle_run: tuple[Path, dict], tmp_path: Path) -> None:
    oracle = oracle_run[1]["overall"]
    for policy in ("random", "forward"):
        o = run_eval(cfg(f"policy={policy}"), 6, tmp_path / policy, progress=False)["overall"]
        # with the oracle stop doing the stopping and the authors' 131-degree view, random walks
        # reach short val goals too; their paths are what is clearly worse
        assert o["sr"] <= oracle["sr"] and o["spl"] < 0.6 * oracle["spl"], (policy, o, oracle)


def test_two_workers_give_the_same_episodes(oracle_run: tuple[Path, dict], tmp_path: Path) -> None:
    run_eval(cfg(), 4, tmp_path / "w2", workers=2, progress=False)
    assert lines(tmp_path / "w2") == lines(oracle_run[0])[:4]


@pytest.mark.slow
def test_ray_gives_the_same_episodes(oracle_run: tuple[Path, dict], tmp_path: Path) -> None:
    import ray  # noqa: F401
    run_eval(cfg(), 2, tmp_path / "ray", workers=2, ray_address="local", progress=False)
    assert lines(tmp_path / "ray") == lines(oracle_run[0])[:2]


def _cli(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", "eval", "run", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_killed_run_resumes_to_the_uninterrupted_result(oracle_run: tuple[Path, dict], tmp_path: Path) -> None:
    out = tmp_path / "killed"
    sets = [x for s in SMALL for x in ("-s", s)]
    args = ["--episodes", "4", "--out", str(out), "--no-progress", *sets]
    proc = _cli(*args)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "episodes.jsonl").exists() and (out / "episodes.jsonl").read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 1 <= (out / "episodes.jsonl").read_text().count("\n") < 4  # killed mid-run
    with open(out / "episodes.jsonl", "a") as fh:  # and a torn line, as a kill mid-write leaves
        fh.write('{"index": 3, "succ')
    again = _cli(*args)
    _, err = again.communicate(timeout=180)
    assert again.returncode == 2 and "--resume" in err and "Traceback" not in err  # no silent overwrite
    resumed = _cli(*args, "--resume")
    _, err = resumed.communicate(timeout=180)
    assert resumed.returncode == 0, err
    assert lines(out) == lines(oracle_run[0])[:4]
    full = json.loads((oracle_run[0] / "results.json").read_text())
    assert json.loads((out / "results.json").read_text())["outcomes"]["success"] <= full["outcomes"]["success"]


def test_bad_input_is_a_clear_error(tmp_path: Path) -> None:
    run_eval(cfg("rules.max_decisions=1"), 1, tmp_path / "a", progress=False)
    with pytest.raises(RunDirError, match="--resume"):
        run_eval(cfg("rules.max_decisions=1"), 1, tmp_path / "a", progress=False)
    with pytest.raises(RunDirError, match="rules.max_decisions: 1 -> 2"):
        run_eval(cfg("rules.max_decisions=2"), 1, tmp_path / "a", resume=True, progress=False)
    with pytest.raises(ValueError, match="unknown spec"):
        cfg("policy=greedy")
    proc = _cli("--episodes", "1", "--out", str(tmp_path / "b"), "--policy", "nonsense")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "unknown spec" in err and len(err.strip().splitlines()) == 1


def test_an_episode_file_of_another_split_is_refused(tmp_path: Path) -> None:
    from compassnav.sim.episode_files import save_episodes
    from compassnav.sim.episodes import sample_objectnav_episodes
    from compassnav.sim.factory import make_simulator

    c = cfg()
    sim = make_simulator(c.sim)
    try:
        sid = sim.scenes("train")[0]
        sim.load_scene(sid)
        eps = sample_objectnav_episodes(sid, sim.navgrid, sim.objects, 1, 0, c.sim.episodes,
                                        success_distance=sim.success_distance)
        path = save_episodes(tmp_path / "train.json.gz", eps, {sid: sim.objects})
    finally:
        sim.close()
    with pytest.raises(ValueError, match="not in split 'val'"):
        run_eval(cfg(f"episodes_file={path}"), 1, tmp_path / "run", progress=False)


def _edit_first_line(run: Path, key: str, value) -> None:
    path = run / "episodes.jsonl"
    rows = path.read_text().splitlines()
    rec = json.loads(rows[0])
    rec[key] = value
    path.write_text("\n".join([json.dumps(rec), *rows[1:]]) + "\n")


def test_resume_and_report_refuse_an_edited_or_damaged_line(tmp_path: Path) -> None:
    """An SPL of 7.5 written into episodes.jsonl used to give an overall SPL of 1.42."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    out = tmp_path / "run"
    run_eval(cfg(), 2, out, progress=False)
    _edit_first_line(out, "spl", 7.5)
    sets = [x for s in SMALL for x in ("--set", s)]
    res = CliRunner().invoke(app, ["eval", "run", "--episodes", "3", "--out", str(out), "--resume", "--no-progress", *sets])
    assert res.exit_code == 2, res.output
    assert f"{out / 'episodes.jsonl'}:1: does not match the digest" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(app, ["eval", "report", str(out)])
    assert res.exit_code == 2 and "episodes.jsonl:1: does not match the digest" in res.output, res.output
    (out / "episodes.jsonl").write_text('{"index": 0, "spl"\n')  # damaged, with its newline: not a torn tail
    res = CliRunner().invoke(app, ["eval", "run", "--episodes", "3", "--out", str(out), "--resume", "--no-progress", *sets])
    assert res.exit_code == 2 and "episodes.jsonl:1: not a JSON line" in res.output, res.output


def test_more_episodes_than_the_split_holds_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    """``--episodes 10**12`` grew memory by ~180 MB/s with no output."""
    import resource

    from typer.testing import CliRunner

    from compassnav.cli.main import app

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    res = CliRunner().invoke(app, ["eval", "run", "--episodes", str(10**12), "--out", str(tmp_path / "run"),
                                   "--no-progress"])
    assert res.exit_code == 2, res.output
    assert "--episodes 1000000000000: split 'val' has" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "run").exists()
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # KiB: no index list was built


def test_a_resume_beside_a_running_evaluation_is_refused(tmp_path: Path) -> None:
    """Without a lock, a --resume beside a running run doubled every episodes.jsonl line."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    out = tmp_path / "run"
    sets = [x for s in SMALL for x in ("--set", s)]
    args = ["--episodes", "20", "--out", str(out), "--no-progress", *sets]
    proc = _cli(*args)
    try:
        deadline = time.monotonic() + 120
        while not (out / "config.json").exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        res = CliRunner().invoke(app, ["eval", "run", *args, "--resume"])
        assert res.exit_code == 2, res.output
        assert f"is in use by pid {proc.pid}" in res.output and "Traceback" not in res.output
    finally:
        proc.kill()
        proc.wait()


def test_scoring_is_recorded_shown_and_fixed_for_a_resume(tmp_path: Path) -> None:
    """`eval run --scoring habitat`: in the run config, the results and the table; a resume
    with the other scoring is refused as any config change; lenient habitat is refused."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    out = tmp_path / "run"
    sets = [x for s in [*SMALL, "rules.max_decisions=2"] for x in ("--set", s)]

    def run_args(where: Path) -> list[str]:
        return ["eval", "run", "--episodes", "1", "--out", str(where), "--no-progress", *sets]

    args = run_args(out)
    res = CliRunner().invoke(app, [*args, "--scoring", "habitat"])
    assert res.exit_code == 0, res.output
    assert "(habitat scoring)" in res.output
    assert json.loads((out / "config.json").read_text())["scoring"] == "habitat"
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["scoring"] == "habitat" and "steps" in results["overall"]
    (row,) = lines(out)
    assert row["steps"] == row["primitive_steps"] + int(row["end"] == "stopped")
    assert "habitat scoring" in (out / "results.md").read_text()
    res = CliRunner().invoke(app, [*args, "--resume"])  # the default scoring is paper: a change
    assert res.exit_code == 2 and "scoring: 'habitat' -> 'paper'" in res.output, res.output
    res = CliRunner().invoke(app, [*run_args(tmp_path / "b"), "--scoring", "habitat", "--lenient"])
    assert res.exit_code == 2 and "rules.lenient" in res.output and "Traceback" not in res.output, res.output
    res = CliRunner().invoke(app, [*run_args(tmp_path / "c"), "--scoring", "nav"])
    assert res.exit_code == 2 and "scoring" in res.output, res.output


def test_under_habitat_scoring_the_oracle_stops_where_habitat_counts_a_success(tmp_path: Path) -> None:
    """The oracle Stop Agent follows the scoring's rule (geodesic within 0.1 m of a view
    point), so oracle + oracle stop succeeds under both scorings, walking further under habitat's."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    spl = {}
    for scoring in ("paper", "habitat"):
        out = tmp_path / scoring
        res = CliRunner().invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "3", "--out", str(out),
                                       "--no-progress", "--scoring", scoring, "--set", "sim.camera.res_factor=8"])
        assert res.exit_code == 0, res.output
        overall = json.loads((out / "results.json").read_text())["overall"]
        assert overall["sr"] == 1.0, overall
        spl[scoring] = overall["spl"]
    assert spl["habitat"] < spl["paper"]
