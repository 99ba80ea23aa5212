"""Sharded writer: schema round trip, atomic shards, resume after kill -9 of a real run."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from compassnav.data.schema import SampleError, row_to_sample, sample_to_row
from compassnav.data.writer import (
    DatasetWriter,
    OutputDirError,
    iter_samples,
    manifest_digest,
    read_manifest,
    shard_paths,
)
from test_data_fixtures import make_sample, make_unit

CLI = [sys.executable, "-m", "compassnav.cli.main"]
SMALL = ["-s", "sim.camera.res_factor=12", "-s", "units_per_shard=1", "--split", "val"]


def test_row_round_trip_and_validation() -> None:
    for s in (make_sample(1, 2), make_sample(1, 3, task="iin"), make_sample(2, 0, sft=True)):
        assert row_to_sample(sample_to_row(s)) == s
    bad = make_sample(1, 2)
    for change, field in [({"optimal_id": 2}, "optimal_id"), ({"certainty": 1.5}, "certainty"),
                          ({"task": "vln"}, "task"), ({"image": b"not an image"}, "image"),
                          ({"candidates": bad.candidates[1:]}, "candidate ids")]:
        with pytest.raises(SampleError, match=field):
            sample_to_row(dataclasses.replace(bad, **change))
    with pytest.raises(SampleError, match="goal_image"):
        sample_to_row(dataclasses.replace(make_sample(1, 1, task="iin"), goal_image=None))


def test_shards_are_unit_ordered_whatever_the_arrival_order(tmp_path: Path) -> None:
    outs = []
    for name, order in (("a", [0, 1, 2, 3, 4]), ("b", [4, 2, 0, 3, 1])):
        w = DatasetWriter(tmp_path / name, num_units=5, seed=0, config={"x": 1}, units_per_shard=2)
        for u in order:
            w.add(make_unit(u))
        m = w.close()
        assert m["status"] == "complete" and m["counts"]["samples"] == 15
        outs.append([p.read_bytes() for p in shard_paths(tmp_path / name, verify=True)])
    assert outs[0] == outs[1]
    assert not list((tmp_path / "a").glob(".*.tmp"))
    ids = [s.sample_id for s in iter_samples(tmp_path / "a")]
    assert ids == sorted(ids) and len(set(ids)) == 15


def test_output_dir_rules(tmp_path: Path) -> None:
    (tmp_path / "junk.txt").write_text("x")
    with pytest.raises(OutputDirError, match="not empty"):
        DatasetWriter(tmp_path, num_units=2, seed=0, config={})
    with pytest.raises(OutputDirError, match="no manifest"):
        DatasetWriter(tmp_path, num_units=2, seed=0, config={}, resume=True)
    out = tmp_path / "run"
    w = DatasetWriter(out, num_units=4, seed=0, config={"a": 1}, units_per_shard=2)
    w.add(make_unit(1))
    w.add(make_unit(0))  # group 0 complete -> shard written
    w.add(make_unit(3))  # group 1 incomplete -> lost on "crash"
    (out / ".rft-00001-of-00002.parquet.999.tmp").write_bytes(b"torn")  # a killed write
    with pytest.raises(OutputDirError, match="seed"):
        DatasetWriter(out, num_units=4, seed=1, config={"a": 1}, units_per_shard=2, resume=True)
    w2 = DatasetWriter(out, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True)
    assert w2.pending_units() == [2, 3] and not list(out.glob(".*.tmp"))
    with pytest.raises(ValueError, match="already written"):
        w2.add(make_unit(0))
    w2.add(make_unit(3))
    w2.add(make_unit(2))
    assert w2.close()["counts"]["samples"] == 12
    # a damaged shard is detected and its units regenerated on resume
    victim = shard_paths(out)[0]
    victim.write_bytes(victim.read_bytes()[:-10])
    w3 = DatasetWriter(out, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True)
    assert w3.pending_units() == [0, 1]


def _generate(out: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
    return subprocess.Popen([*CLI, "data", "generate", "--episodes", "6", "--seed", "3", "--out", str(out), "--quiet", *SMALL, *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


KILL_AFTER_UNITS = 2
"""The killed run is stopped once this many units (one shard each) are on disk."""

# Runs the same generation as the CLI, but blocks (never finishes) once KILL_AFTER_UNITS
# units are written and says so on stdout: the kill then always lands in a run that has
# exactly that many shards, however fast the units are.
_BLOCKING_RUN = """
import sys, threading
from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.generate import generate_dataset
out, kill_after, episodes, seed, *overrides = sys.argv[1:]
cfg = load_config(GenDataConfig, None, overrides)
def on_unit(result, done, total):
    if done == int(kill_after):
        print("written", flush=True)
        threading.Event().wait()
generate_dataset(cfg, episodes=int(episodes), seed=int(seed), out=out, on_unit=on_unit)
"""


def _overrides() -> list[str]:
    """SMALL's CLI options as config overrides (``-s k=v`` -> ``k=v``, ``--split s`` -> ``split=s``)."""
    return [f"split={v}" if k == "--split" else v for k, v in zip(SMALL[::2], SMALL[1::2], strict=True)]


@pytest.mark.slow
def test_kill_and_resume_equals_uninterrupted(tmp_path: Path) -> None:
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    p = _generate(ref)
    assert p.wait(timeout=300) == 0, p.stderr.read().decode()[-2000:]
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
    victim = subprocess.Popen([sys.executable, "-c", _BLOCKING_RUN, str(cut), str(KILL_AFTER_UNITS), "6", "3", *_overrides()],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    line = victim.stdout.readline()  # blocks until the run has written its shards (or died)
    assert line == b"written\n", victim.stderr.read().decode()[-2000:]
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    partial = read_manifest(cut)
    assert partial["status"] == "in_progress" and len(partial["shards"]) == KILL_AFTER_UNITS
    again = _generate(cut)  # no --resume: refused
    assert again.wait(timeout=60) == 2 and b"--resume" in again.stderr.read()
    resumed = _generate(cut, "--resume")
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read().decode()[-2000:]
    a, b = read_manifest(ref), read_manifest(cut)
    assert b["status"] == "complete" and a["counts"] == b["counts"]
    assert [s["sha256"] for s in a["shards"]] == [s["sha256"] for s in b["shards"]]
    assert [p.read_bytes() for p in shard_paths(ref)] == [p.read_bytes() for p in shard_paths(cut, verify=True)]
    assert b["last_run"]["units_run"] < 6
    assert manifest_digest(a) == manifest_digest(b)  # only the run block (timing, host) differs


def test_generate_refuses_units_beyond_the_split(tmp_path: Path) -> None:
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.generate import SplitTooSmallError, check_units_fit_split, generate_dataset
    from compassnav.sim.procedural.scenes import split_size

    last = split_size("val") - 1
    cfg = load_config(GenDataConfig, None, ["split=val", f"scene_offset={last}"])
    k = cfg.episodes_per_scene
    check_units_fit_split(cfg, k)  # exactly the last scene's episodes fit
    with pytest.raises(SplitTooSmallError, match=f"at most {k} episodes fit"):
        check_units_fit_split(cfg, k + 1)
    with pytest.raises(ValueError, match=f"has {last + 1} scenes"):
        generate_dataset(cfg, episodes=k + 1, seed=0, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()  # refused before anything was written
    from typer.testing import CliRunner

    from compassnav.cli.data import app

    res = CliRunner().invoke(app, ["generate", "--split", "val", "--episodes", str(k + 1), "--out", str(tmp_path / "o"),
                                   "--quiet", "-s", f"scene_offset={last}"])
    assert res.exit_code == 2 and "at most" in res.output
