"""Issue 10, datasets on disk: the run lock, shard verification, strict manifests, what
resume and export may delete, and the one-line errors of damaged inputs. Real CLI
processes on real files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from compassnav.data.lock import DirectoryLocked, exclusive, lock_path
from compassnav.data.writer import DatasetWriter, OutputDirError, read_manifest
from reliab_helpers import ENV, assert_one_line_error, cli, copy_dataset, edit_manifest, invoke
from test_data_fixtures import make_unit

LOCK_WAIT_S = 60


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> Path:
    """A complete 3-unit RFT dataset in 2 shards (no simulator needed)."""
    out = tmp_path_factory.mktemp("syn") / "rft"
    w = DatasetWriter(out, num_units=3, seed=0, config={}, units_per_shard=2)
    for u in range(3):
        w.add(make_unit(u))
    w.close()
    return out


def _shard(data: Path) -> Path:
    return data / read_manifest(data)["shards"][0]["file"]


# ---------------------------------------------------------------- 1. the lock
_HOLD_LOCK = """
import sys
from compassnav.data.lock import exclusive
with exclusive(sys.argv[1]):
    print("held", flush=True)
    sys.stdin.readline()
"""


def test_second_run_on_a_locked_out_is_refused_naming_the_holder(tmp_path: Path) -> None:
    out = tmp_path / "rft"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD_LOCK, str(out)], env=ENV, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        for args in (["data", "generate", "--out", out, "--episodes", "1", "--quiet"],
                     ["data", "generate", "--out", out, "--episodes", "1", "--quiet", "--resume"]):
            assert_one_line_error(cli(*args), "in use by", f"pid {holder.pid}")
        assert not out.exists()  # refused before anything was written
    finally:
        holder.communicate("\n", timeout=LOCK_WAIT_S)
    with exclusive(out):  # released with its holder: the next run takes it
        pass


def test_a_stale_lock_file_does_not_block_and_export_is_locked_too(synthetic: Path, tmp_path: Path) -> None:
    out = tmp_path / "exp"
    lock_path(out).write_text('{"pid": 999999, "host": "gone", "command": "x", "since": "then"}\n')  # a killed holder
    with exclusive(out):  # taken despite the stale file
        res = invoke("data", "export", synthetic, "--format", "hf", "--out", out)
        assert_one_line_error(res, "in use by", f"pid {os.getpid()}")
        with pytest.raises(DirectoryLocked, match="in use by"):
            with exclusive(out):
                pass
    assert invoke("data", "export", synthetic, "--format", "hf", "--out", out).returncode == 0


# ---------------------------------------------------------------- 2. verification
@pytest.mark.parametrize("damage", ["flip", "zero_hash", "rewrite"])
def test_export_and_stats_refuse_a_shard_that_does_not_match(synthetic: Path, tmp_path: Path, damage: str) -> None:
    data = copy_dataset(synthetic, tmp_path / "d")
    shard = _shard(data)
    if damage == "flip":
        raw = bytearray(shard.read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        raw[len(raw) // 2 + 1] ^= 0xFF
        shard.write_bytes(bytes(raw))
    elif damage == "zero_hash":
        edit_manifest(data, lambda m: m["shards"][0].update(sha256="0" * 64))
    else:  # a whole valid parquet file with other content
        import pyarrow.parquet as pq

        table = pq.read_table(shard)
        pq.write_table(table.set_column(table.schema.get_field_index("goal"), "goal", [["bed"] * len(table)]), shard)
    res = invoke("data", "export", data, "--format", "verl", "--out", tmp_path / "x")
    assert_one_line_error(res, shard.name, "sha256")
    assert not (tmp_path / "x").exists()
    assert_one_line_error(invoke("data", "stats", data, "--out", tmp_path / "st"), shard.name, "sha256")
    if damage == "rewrite":  # --no-verify: for the brave, it reads what is there
        assert invoke("data", "stats", data, "--out", tmp_path / "st", "--no-verify").returncode == 0


@pytest.mark.parametrize(("entry", "problem"), [("../escape.parquet", "plain file name"),
                                                  ("/etc/passwd", "plain file name"),
                                                  ("twice", "listed twice")])
def test_manifest_entries_must_be_plain_names_listed_once(synthetic: Path, tmp_path: Path, entry: str, problem: str) -> None:
    data = copy_dataset(synthetic, tmp_path / "d")

    def edit(m: dict) -> None:
        if entry == "twice":
            m["shards"][1]["file"] = m["shards"][0]["file"]
        else:
            m["shards"][0]["file"] = entry

    edit_manifest(data, edit)
    assert_one_line_error(invoke("data", "export", data, "--format", "hf", "--out", tmp_path / "x"), problem)


# ---------------------------------------------------------------- 5. export --overwrite
def test_overwrite_replaces_only_a_previous_export(synthetic: Path, tmp_path: Path) -> None:
    out = tmp_path / "exp"
    assert invoke("data", "export", synthetic, "--format", "verl", "--out", out).returncode == 0
    assert invoke("data", "export", synthetic, "--format", "verl", "--out", out, "--overwrite").returncode == 0
    other = copy_dataset(synthetic, tmp_path / "other-dataset")
    before = sorted(p.name for p in other.iterdir())
    assert_one_line_error(invoke("data", "export", synthetic, "--format", "verl", "--out", other, "--overwrite"), "dataset")
    assert sorted(p.name for p in other.iterdir()) == before
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    assert_one_line_error(invoke("data", "export", synthetic, "--format", "verl", "--out", home, "--overwrite"),
                          "not a previous compassnav export")
    assert (home / "thesis.tex").read_text() == "years of work"
    link = tmp_path / "link"
    link.symlink_to(out)  # a symlink to a previous export: the target is replaced, the link stays
    res = invoke("data", "export", synthetic, "--format", "verl", "--out", link, "--overwrite")
    assert res.returncode == 0, res.stderr
    assert link.is_symlink() and (link / "train.parquet").is_file()


def test_a_failed_export_leaves_nothing_that_looks_valid(synthetic: Path, tmp_path: Path, monkeypatch) -> None:
    from compassnav.data.exports import ExportError, export, verl

    def broken(out: Path) -> int:
        raise ExportError("loader rejected row 0")

    monkeypatch.setattr(verl, "check", broken)
    with pytest.raises(ExportError, match="row 0"):
        export(synthetic, "verl", tmp_path / "exp")
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".compassnav-lock")) == []


# ---------------------------------------------------------------- 6, 7. what resume touches
def test_resume_keeps_user_files_and_a_first_shard_crash_is_resumable(synthetic: Path, tmp_path: Path) -> None:
    data = copy_dataset(synthetic, tmp_path / "d")
    edit_manifest(data, lambda m: (m["shards"].pop(), m.update(status="in_progress")))  # last shard unrecorded
    backup = data / "rft-00000-of-00002.backup.parquet"
    backup.write_bytes(_shard(data).read_bytes())
    notes = data / ".notes.tmp"
    notes.write_text("mine")
    w = DatasetWriter(data, num_units=3, seed=0, config={}, units_per_shard=2, resume=True)
    assert w.pending_units() == [2] and backup.exists() and notes.read_text() == "mine"
    # a run killed during its first shard: the manifest is already there, in progress
    fresh = tmp_path / "fresh"
    DatasetWriter(fresh, num_units=2, seed=0, config={}, units_per_shard=1)
    assert read_manifest(fresh)["status"] == "in_progress" and read_manifest(fresh)["shards"] == []
    (fresh / ".rft-00000-of-00002.parquet.4242.tmp").write_bytes(b"torn")
    w = DatasetWriter(fresh, num_units=2, seed=0, config={}, units_per_shard=1, resume=True)
    assert w.pending_units() == [0, 1] and not list(fresh.glob(".*.tmp"))
    only_temp = tmp_path / "only-temp"  # an older run's temp file alone: cleaned, not "not empty"
    only_temp.mkdir()
    (only_temp / ".rft-00000-of-00002.parquet.77.tmp").write_bytes(b"torn")
    DatasetWriter(only_temp, num_units=2, seed=0, config={}, units_per_shard=1)


# ---------------------------------------------------------------- 13, 15. damaged inputs, messages
@pytest.mark.parametrize(("text", "needle"), [("{not json", "not valid strict JSON"),
                                                ('{"kind": "rft", "kind": "sft"}', "duplicate key"),
                                                ('{"kind": "rft", "status": "complete"}', "has no 'num_units'")])
def test_bad_manifest_is_one_line_for_export_stats_and_resume(synthetic: Path, tmp_path: Path, text: str, needle: str) -> None:
    data = copy_dataset(synthetic, tmp_path / "d")
    (data / "manifest.json").write_text(text)
    assert_one_line_error(invoke("data", "export", data, "--format", "hf", "--out", tmp_path / "x"), needle)
    assert_one_line_error(invoke("data", "stats", data, "--out", tmp_path / "st"), needle)
    with pytest.raises(ValueError, match=needle):
        DatasetWriter(data, num_units=3, seed=0, config={}, units_per_shard=2, resume=True)


def test_truncated_shard_stats_out_and_empty_export_are_one_line(synthetic: Path, tmp_path: Path) -> None:
    data = copy_dataset(synthetic, tmp_path / "d")
    shard = _shard(data)
    shard.write_bytes(shard.read_bytes()[: shard.stat().st_size // 2])
    assert_one_line_error(invoke("data", "export", data, "--format", "hf", "--out", tmp_path / "x", "--no-verify"),
                          shard.name, "not readable parquet")
    (tmp_path / "afile").write_text("x")
    assert_one_line_error(invoke("data", "stats", synthetic, "--out", tmp_path / "afile"), "not a directory")
    assert_one_line_error(invoke("data", "stats", synthetic, "--out", tmp_path / "afile" / "sub"), "stats --out")
    empty = tmp_path / "empty"
    DatasetWriter(empty, num_units=1, seed=0, config={}).add(make_unit(0, steps=0))
    assert_one_line_error(invoke("data", "export", empty, "--format", "hf", "--out", tmp_path / "e"), "no samples")


def test_stats_of_an_in_progress_run_warns(synthetic: Path, tmp_path: Path) -> None:
    data = copy_dataset(synthetic, tmp_path / "d")
    edit_manifest(data, lambda m: (m["shards"].pop(), m.update(status="in_progress")))
    res = invoke("data", "stats", data, "--out", tmp_path / "st")
    assert res.returncode == 0 and "warning:" in res.stderr and "unfinished run" in res.stderr


def test_resume_names_every_differing_key(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "d", num_units=2, seed=0, config={"a": 1, "b": {"c": 2}, "d": 3})
    w.add(make_unit(0))
    with pytest.raises(OutputDirError, match=r"config\.a differs.*also differing: config\.b\.c"):
        DatasetWriter(tmp_path / "d", num_units=2, seed=0, config={"a": 5, "b": {"c": 9}, "d": 3}, resume=True)


def test_manifest_never_holds_infinity(tmp_path: Path) -> None:
    res = invoke("data", "generate", "--out", tmp_path / "d", "--quiet", "-s", "backtracking.distance_tolerance=.inf")
    assert_one_line_error(res, "distance_tolerance", "finite")
    assert not (tmp_path / "d" / "manifest.json").exists()
    with pytest.raises(ValueError, match="Out of range float"):  # the writer itself writes strict JSON only
        DatasetWriter(tmp_path / "e", num_units=1, seed=0, config={"x": float("inf")})
    assert not (tmp_path / "e" / "manifest.json").exists()
