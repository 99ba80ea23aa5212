"""``RUN_DIR/episodes.jsonl``: one result line per finished episode, appended atomically.

Each line is written with a single ``write`` on an ``O_APPEND`` descriptor and fsynced
before the next episode counts as done, so a kill leaves at most one torn last line. On
``--resume`` the file is read back, a torn tail is cut off, and the episodes already
there are skipped; a line per episode index (the first wins if a crash ever wrote one
twice). The run's config is kept beside it (``config.json``) and a resumed run must
present the same one (``episodes`` may grow).

Each line carries the sha256 of its own content (:data:`LINE_DIGEST`), and every reader
(:func:`read_episode_lines`: resume, the report) checks it: a line edited by hand (an SPL of
7.5 gave an overall SPL of 1.42) or damaged is refused naming the file and the line.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

EPISODES_FILE = "episodes.jsonl"
CONFIG_FILE = "config.json"
GROWABLE_KEYS = ("episodes",)
ASSET_SOURCE_KEY = "asset_source"
"""The run config's record of what the houses are furnished from (``eval.run``)."""
LINE_DIGEST = "line_sha256"
"""Key of each line's digest: sha256 of the line's JSON without it (sorted keys)."""


class RunDirError(ValueError):
    """The run directory cannot be used as asked (exists without --resume, config differs)."""


def _fsync_write(path: Path, data: bytes) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class EpisodeFileError(RunDirError):
    """A line of ``episodes.jsonl`` is not what the run wrote (damaged or edited)."""


def _canonical(record: dict[str, Any]) -> bytes:
    return json.dumps(record, ensure_ascii=False, sort_keys=True).encode()


def seal(record: dict[str, Any]) -> bytes:
    """One ``episodes.jsonl`` line: the record plus the digest of its content."""
    digest = hashlib.sha256(_canonical(record)).hexdigest()
    return _canonical({**record, LINE_DIGEST: digest}) + b"\n"


def _unseal(line: bytes, where: str) -> dict[str, Any]:
    try:
        rec = json.loads(line)
    except (ValueError, RecursionError) as exc:
        raise EpisodeFileError(f"{where}: not a JSON line ({exc})") from None
    if not isinstance(rec, dict):
        raise EpisodeFileError(f"{where}: not a JSON object")
    digest = rec.pop(LINE_DIGEST, None)
    if digest != hashlib.sha256(_canonical(rec)).hexdigest():
        raise EpisodeFileError(f"{where}: does not match the digest the run wrote (edited or damaged); "
                               "restore the line, or delete it and --resume to rerun that episode")
    if not isinstance(rec.get("index"), int) or isinstance(rec.get("index"), bool):
        raise EpisodeFileError(f"{where}: no integer 'index'")
    return rec


def read_episode_lines(path: Path) -> tuple[list[dict[str, Any]], int]:
    """The verified records of an ``episodes.jsonl`` and the length in bytes of a torn last
    line (a kill mid-write: no newline yet), which the caller may cut off."""
    raw = Path(path).read_bytes()
    *lines, tail = raw.split(b"\n")
    records = [_unseal(line, f"{path}:{n}") for n, line in enumerate(lines, 1) if line.strip()]
    return records, len(tail)


class EpisodeStore:
    def __init__(self, out: Path, config: dict[str, Any], resume: bool) -> None:
        self.out = Path(out)
        self.path = self.out / EPISODES_FILE
        cfg_path = self.out / CONFIG_FILE
        self.results: dict[int, dict[str, Any]] = {}
        if cfg_path.exists() or self.path.exists():
            if not resume:
                raise RunDirError(f"{self.out} already holds a run: pass --resume to continue it, or use another --out")
            if cfg_path.exists():
                old = json.loads(cfg_path.read_text(encoding="utf-8"))
                from compassnav.sim.assets.source import mixed_sources  # noqa: PLC0415  (on resume only)

                mix = mixed_sources(old.get(ASSET_SOURCE_KEY), config.get(ASSET_SOURCE_KEY))
                if mix:
                    raise RunDirError(f"--resume of {self.out}: {mix} (use another --out)")
                skip = (*GROWABLE_KEYS, ASSET_SOURCE_KEY)  # the asset source is compared above
                diff = _first_difference({k: v for k, v in old.items() if k not in skip},
                                         {k: v for k, v in config.items() if k not in skip})
                if diff:
                    raise RunDirError(f"--resume with a different config: {diff} (use another --out)")
            self._load()
        self.out.mkdir(parents=True, exist_ok=True)
        _fsync_write(cfg_path, json.dumps(config, indent=2, sort_keys=True).encode())

    def _load(self) -> None:
        if not self.path.exists():
            return
        records, torn = read_episode_lines(self.path)
        for rec in records:
            self.results.setdefault(rec["index"], rec)
        if torn:  # killed mid-write: drop the fragment (its episode reruns)
            with open(self.path, "r+b") as fh:
                fh.truncate(self.path.stat().st_size - torn)
                fh.flush()
                os.fsync(fh.fileno())

    def done(self) -> set[int]:
        return set(self.results)

    def append(self, result: dict[str, Any]) -> None:
        line = seal(result)
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            written = os.write(fd, line)
            if written != len(line):
                raise OSError(f"short write to {self.path} ({written} of {len(line)} bytes): disk full?")
            os.fsync(fd)
        finally:
            os.close(fd)
        self.results.setdefault(int(result["index"]), result)

    def ordered(self) -> list[dict[str, Any]]:
        return [self.results[i] for i in sorted(self.results)]


def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r} -> {b!r}"


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) atomically: a kill leaves the old file or the new one."""
    _fsync_write(path, text.encode("utf-8"))


def write_json(path: Path, obj: Any) -> None:
    _fsync_write(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())
