"""Issue 10, the command line: signals, one-line errors for every bad input, strict
configs, option precedence, episodes files and IIN distillation."""

from __future__ import annotations

import base64
import errno
import io
import os
import signal
import time
from pathlib import Path

import pytest
from PIL import Image

from compassnav.data.writer import read_manifest
from reliab_helpers import SMALL, assert_one_line_error, generate, invoke, popen

BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8))
SPAWN_WAIT_S = 90
WORKERS_BUSY_S = 1.0  # let the workers start their units before the signal


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


# ---------------------------------------------------------------- 11. signals
def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow  # two runs that each spawn two workers
@pytest.mark.parametrize(("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_signal_stops_workers_and_exits_with_the_usual_code(tmp_path: Path, sig: int, code: int, word: str) -> None:
    # more episodes than the run can finish before the signal, even on an idle machine; and
    # SIGINT at its default in the child: a test run started in the background of a
    # non-interactive shell (`pytest &`) inherits SIGINT ignored, and so would the CLI
    proc = popen("data", "generate", "--out", tmp_path / "rft", "--episodes", "64", "--workers", "2", "--quiet",
                 *SMALL, start_new_session=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + SPAWN_WAIT_S
    while len(_children(proc.pid)) < 2:  # the two workers (the resource tracker may come too)
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    time.sleep(WORKERS_BUSY_S)
    kids = _children(proc.pid)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # what a terminal's Ctrl-C does: the whole group
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=SPAWN_WAIT_S)
    assert proc.returncode == code and "Traceback" not in err, err[-3000:]
    assert [ln for ln in err.splitlines() if ln.strip()] == [ln for ln in err.splitlines() if word in ln], err
    deadline = time.monotonic() + SPAWN_WAIT_S
    while any(_alive(k) for k in kids):
        assert time.monotonic() < deadline, [k for k in kids if _alive(k)]
        time.sleep(0.1)


EVAL_SMALL = ["-s", "sim.camera.width=160", "-s", "sim.camera.height=120", "-s", "artifacts.frames=false",
              "-s", "artifacts.video=false", "--no-progress"]
PARENT_DEATH_S = 10.0
"""How long the workers of a killed parent may outlive it (the kernel kills them at once)."""


@pytest.mark.slow  # each run spawns two workers
@pytest.mark.parametrize("command", [
    ["data", "generate", "--episodes", "40", "--workers", "2", "--quiet", *SMALL],
    ["eval", "run", "--episodes", "40", "--workers", "2", *EVAL_SMALL],
])
def test_workers_die_with_a_parent_killed_by_sigkill(tmp_path: Path, command: list[str]) -> None:
    """``kill -9`` of the parent left its workers running (450 MB each), still writing files."""
    proc = popen(*command, "--out", tmp_path / "out", start_new_session=True)
    deadline = time.monotonic() + SPAWN_WAIT_S
    while len(_children(proc.pid)) < 2:
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    time.sleep(WORKERS_BUSY_S)
    kids = _children(proc.pid)
    proc.kill()
    proc.communicate(timeout=SPAWN_WAIT_S)
    deadline = time.monotonic() + PARENT_DEATH_S
    while any(_alive(k) for k in kids):
        assert time.monotonic() < deadline, f"workers outlived their parent: {[k for k in kids if _alive(k)]}"
        time.sleep(0.1)


# ---------------------------------------------------------------- 10, 14, 15. configs
def test_yaml_alias_bomb_is_refused_fast_without_echo(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BOMB)
    t0 = time.monotonic()
    line = assert_one_line_error(invoke("data", "generate", "--config", bomb, "--out", tmp_path / "o"), "aliases", "bomb.yaml")
    assert time.monotonic() - t0 < 5 and len(line) < 400


@pytest.mark.parametrize(("content", "needles"), [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", ("run.yaml", "not UTF-8 text")),
    (b"units_per_shard: 1\nunits_per_shard: 2\n", ("run.yaml", "duplicate key")),
    (b"units_per_shard: true\n", ("units_per_shard", "valid integer")),
    (b"units_per_shard: 2.0\n", ("units_per_shard", "valid integer")),
])
def test_config_file_garbage_is_one_line(tmp_path: Path, content: bytes, needles: tuple[str, ...]) -> None:
    cfg = tmp_path / "run.yaml"
    cfg.write_bytes(content)
    assert_one_line_error(invoke("data", "generate", "--config", cfg, "--out", tmp_path / "o"), *needles)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value", ["true", "2.0", "'8'"])
def test_overrides_have_strict_types(tmp_path: Path, value: str) -> None:
    assert_one_line_error(invoke("data", "generate", "--out", tmp_path / "o", "-s", f"units_per_shard={value}"),
                          "units_per_shard")


# ---------------------------------------------------------------- 13. one-line errors
@pytest.mark.parametrize(("args", "needle"), [
    (["--seed", str(2**63)], "--seed must be"),
    (["--workers", "100000"], "--workers must be"),
    (["--ray-address", "127.0.0.1:1"], "cannot reach the Ray cluster"),
    (["-s", "episodes_file=/nonexistent/e.json.gz"], "does not exist"),
    (["-s", "episodes_file=TEXT"], "not gzip-compressed"),
    (["-s", "episodes_file=EMPTY"], "holds no episodes"),
])
def test_generate_refuses_bad_arguments_before_touching_out(tmp_path: Path, args: list[str], needle: str) -> None:
    import gzip

    (tmp_path / "t.json.gz").write_text("not gzip")
    with gzip.open(tmp_path / "e.json.gz", "wt") as fh:
        fh.write('{"episodes": []}')
    args = [a.replace("TEXT", str(tmp_path / "t.json.gz")).replace("EMPTY", str(tmp_path / "e.json.gz")) for a in args]
    t0 = time.monotonic()
    assert_one_line_error(invoke("data", "generate", "--out", tmp_path / "o", "--quiet", *args), needle)
    assert not (tmp_path / "o").exists() and time.monotonic() - t0 < 10


def test_disk_full_is_one_line_and_resumable(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "rft"
    real_fsync = os.fsync

    def full(fd: int) -> None:
        if "rft-00001-of" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full)
    res = invoke("data", "generate", "--out", out, "--episodes", "2", "--quiet", *SMALL)
    assert_one_line_error(res, "disk full", "rft-00001-of-00002.parquet", "--resume")
    assert not list(out.glob(".*.tmp")) and len(read_manifest(out)["shards"]) == 1
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert invoke("data", "generate", "--out", out, "--episodes", "2", "--quiet", "--resume", *SMALL).returncode == 0
    assert read_manifest(out)["status"] == "complete"
    from compassnav.data.exports import easyr1

    def no_space(*args, **kw):
        raise OSError(errno.ENOSPC, "No space left on device", "train.parquet")

    monkeypatch.setattr(easyr1, "write_parquet", no_space)
    assert_one_line_error(invoke("data", "export", out, "--format", "easyr1", "--out", tmp_path / "x"), "disk full")
    assert not (tmp_path / "x").exists()


# ---------------------------------------------------------------- 14. reward score
@pytest.mark.parametrize(("distances", "needle"), [("{}", "empty"), ("[]", "empty"), ("[1.0, -2.0]", "negative"),
                                                    ('{"1": 2.0, "1": 3.0}', "twice")])
def test_reward_score_refuses_garbage_distances(distances: str, needle: str) -> None:
    assert_one_line_error(invoke("reward", "score", "--distances", distances, "--response", "<answer>1</answer>"), needle)
    assert invoke("reward", "score", "--distances", "[1.0, 2.0]", "--response", "\x00garbage").returncode == 0


# ---------------------------------------------------------------- 15. sim preview
def test_sim_preview_into_a_directory_says_where_it_wrote(tmp_path: Path) -> None:
    res = invoke("sim", "preview", "--out", tmp_path, "-s", "camera.width=160", "-s", "camera.height=120")
    assert res.returncode == 0, res.stderr
    written = Path(res.stdout.strip().removeprefix("wrote "))
    assert written.parent == tmp_path and written.is_file()


# ---------------------------------------------------------------- 16. episodes files, narrow skips
def test_episodes_file_generates_and_bugs_propagate(tmp_path: Path, monkeypatch) -> None:
    eps = tmp_path / "eps.json.gz"
    assert invoke("sim", "episodes", "--split", "val", "--count", "2", "--scenes", "1", "--out", eps).returncode == 0
    res = generate(tmp_path / "rft", "-s", f"episodes_file={eps}")
    assert res.returncode == 0, res.stderr
    c = read_manifest(tmp_path / "rft")["counts"]
    assert c["samples"] > 0 and c["units_failed"] == 0 and c["units_skipped"] == 0
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.gendata import GenDataAgent
    from compassnav.data.parallel import UnitRunner

    def bug(self, ep, unit):
        raise RuntimeError("a bug in the agent")

    monkeypatch.setattr(GenDataAgent, "run_episode", bug)
    runner = UnitRunner(load_config(GenDataConfig, None, ["split=val", f"episodes_file={eps}"]), 0)
    try:
        with pytest.raises(RuntimeError, match="a bug in the agent"):  # never a counted skip
            runner.run(0)
    finally:
        runner.close()


# ---------------------------------------------------------------- 17. precedence
@pytest.mark.parametrize("command", ["generate", "distill"])
def test_precedence_defaults_config_flags_set(tmp_path: Path, monkeypatch, command: str) -> None:
    import compassnav.data.distill as distill
    import compassnav.data.generate as gen

    seen = []

    def capture(cfg, *args, **kw):
        seen.append((cfg.task, cfg.split))
        raise ValueError("captured")

    monkeypatch.setattr(gen, "generate_dataset", capture)
    monkeypatch.setattr(distill, "distill_dataset", capture)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("task: iin\nsplit: val\n")
    base = [command, "--out", tmp_path / "o", "--quiet", "--config", cfg]
    if command == "distill":
        base += ["--teacher-url", "http://127.0.0.1:9/v1", "--model", "m"]
    for extra in ([], ["--split", "test"], ["--split", "test", "-s", "split=val"], ["--task", "objectnav"]):
        assert_one_line_error(invoke("data", *base, *extra), "captured")
    assert seen == [("iin", "val"), ("iin", "test"), ("iin", "val"), ("objectnav", "val")]


# ---------------------------------------------------------------- 18. IIN distillation
def test_iin_distillation_shows_the_teacher_the_composite_view(tmp_path: Path) -> None:
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig, TeacherConfig
    from compassnav.data.distill import distill_dataset
    from compassnav.data.writer import iter_samples
    from test_data_reliab_teacher import _serve

    httpd, handler, url = _serve()
    try:
        cfg = load_config(GenDataConfig, None, ["task=iin", "split=val", "sim.profile=habitat-objectnav",
                                                    "sim.camera.width=160", "sim.camera.height=120"])
        m = distill_dataset(cfg, TeacherConfig(url=url, model="m", retries=0), episodes=1, seed=0,
                            out=tmp_path / "sft", cache_path=tmp_path / "c.jsonl")
    finally:
        httpd.shutdown()
    assert m["counts"]["units_failed"] == 0 and m["status"] == "complete" and handler.calls
    for call in handler.calls:
        image = [c for c in call["messages"][1]["content"] if c["type"] == "image_url"][0]["image_url"]["url"]
        w, h = Image.open(io.BytesIO(base64.b64decode(image.split(",", 1)[1]))).size
        assert w > 2 * 160 and h > 120  # the observation and the goal image side by side
    assert all(s.task == "iin" and s.goal_image is not None for s in iter_samples(tmp_path / "sft"))

