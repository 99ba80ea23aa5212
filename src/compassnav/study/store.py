"""A study directory: its config, the jobs' results, their work files and logs.

Layout, under ``<out>`` (``compassnav study run --out``)::

    study.json             the config (a resume with another config refuses, naming keys)
    results/<job>.json     one small result per finished job: commit these
    failed/<job>.json      the last failure of a job (removed when it succeeds)
    logs/<job>.log         each job's log
    work/                  datasets, checkpoints, evaluation runs (rebuilt when missing)
    report/                study.md, index.html, curves.png

Results are written atomically (temp file, fsync, rename): a kill leaves either the old
state or the new one, never half a file, and a half-finished job simply has no result.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from compassnav.study.config import StudyConfig

CONFIG_FILE = "study.json"
RESULTS, FAILED, LOGS, WORK, REPORT = "results", "failed", "logs", "work", "report"


class StudyDirError(ValueError):
    """The directory holds another study, or a file of it cannot be read."""


def write_json_atomic(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(obj, indent=1, sort_keys=True, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise StudyDirError(f"{path}: unreadable ({exc}); delete it to redo that job") from None


def _diff_keys(old: Any, new: Any, prefix: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        keys: list[str] = []
        for k in sorted(set(old) | set(new)):
            keys += _diff_keys(old.get(k), new.get(k), f"{prefix}{k}.")
        return keys
    return [] if old == new else [prefix.rstrip(".")]


class StudyDir:
    """Paths and results of one study directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    # -- config ------------------------------------------------------------------------------
    def saved_config(self) -> StudyConfig | None:
        path = self.root / CONFIG_FILE
        if not path.is_file():
            return None
        try:
            return StudyConfig.model_validate(_read_json(path))
        except ValueError as exc:
            raise StudyDirError(f"{path}: not a study config: {exc}") from None

    def bind(self, cfg: StudyConfig) -> None:
        """Record ``cfg`` as this directory's study, or check it is the recorded one."""
        saved = self.saved_config()
        if saved is None:
            if self.root.is_dir() and any(p.name != REPORT for p in self.root.iterdir()):
                raise StudyDirError(f"{self.root} is not empty and holds no {CONFIG_FILE}: use another --out")
            write_json_atomic(self.root / CONFIG_FILE, cfg.model_dump(mode="json"))
            return
        keys = _diff_keys(saved.model_dump(mode="json"), cfg.model_dump(mode="json"))
        if keys:
            raise StudyDirError(f"{self.root} holds a study with another config (differs in {', '.join(keys)}); "
                                "rerun with its config or use another --out")

    # -- results -----------------------------------------------------------------------------
    def result_path(self, job: str) -> Path:
        return self.root / RESULTS / f"{job}.json"

    def failure_path(self, job: str) -> Path:
        return self.root / FAILED / f"{job}.json"

    def log_path(self, job: str) -> Path:
        return self.root / LOGS / f"{job}.log"

    def has_result(self, job: str) -> bool:
        return self.result_path(job).is_file()

    def result(self, job: str) -> dict[str, Any]:
        return _read_json(self.result_path(job))

    def results(self) -> dict[str, dict[str, Any]]:
        """Every finished job's result, by job name."""
        base = self.root / RESULTS
        return {str(p.relative_to(base).with_suffix("")): _read_json(p) for p in sorted(base.rglob("*.json"))}

    def failures(self) -> dict[str, dict[str, Any]]:
        base = self.root / FAILED
        return {str(p.relative_to(base).with_suffix("")): _read_json(p) for p in sorted(base.rglob("*.json"))}

    def work(self, *parts: str) -> Path:
        return self.root.joinpath(WORK, *parts)

    def report_dir(self) -> Path:
        return self.root / REPORT
