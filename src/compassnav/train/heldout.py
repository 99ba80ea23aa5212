"""Which decisions a score was measured on, and whether a model saw their scenes in training.

A navigator is judged on scenes it never saw: top-1 on its own training set says how well
it memorised, not how well it navigates. So every trained checkpoint records its training
data (:data:`TRAINING_DATA`, beside ``summary.json`` and inside ``merged/``: the dataset,
its split(s) and the scene ids of the samples used, plus the base model's own record, so
an RFT model started from SFT names both sets), and every offline evaluation names the
set it scored (:class:`DataIdentity`) and the scenes it shares with each model's
training data. Held-out means: split by scene, no scene in common.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from compassnav.data.manifest import read_manifest, read_shard, shard_paths

TRAINING_DATA = "training_data.json"
SCENE_COLUMN = "scene_id"
UNKNOWN_SPLIT = "unknown"
STOP_FILE_KEY = "stop_file"
"""The manifest's key of a unit group's stop-sample shard (beside ``file``, the decisions')."""


@dataclass(frozen=True)
class DataIdentity:
    """A dataset as scored or trained on: its directory, split(s), scenes and sample count."""

    path: str
    splits: list[str]
    scene_ids: list[str]
    samples: int

    def describe(self) -> str:
        """``"40 decisions from 4 val scenes"``."""
        n = len(self.scene_ids)
        return f"{self.samples} decisions from {n} {'/'.join(self.splits)} scene{'s' if n != 1 else ''}"


@dataclass(frozen=True)
class TrainingRecord:
    """What a checkpoint was trained on: its own stage's data and its base model's record."""

    stage: str
    data: DataIdentity
    base: TrainingRecord | None = None
    scene_ids: list[str] = field(default_factory=list)
    """Every scene of the lineage (this stage's and the base model's)."""


def _splits(manifest: dict[str, Any], scenes: list[str]) -> list[str]:
    cfg = manifest.get("config") or {}
    split = cfg.get("split") if isinstance(cfg, dict) else None
    if isinstance(split, str):
        return [split]
    parts = {s.split("/")[1] for s in scenes if s.count("/") == 2}  # "procedural/val/00003"
    return sorted(parts) or [UNKNOWN_SPLIT]


def _scenes(data_dir: Path, file_key: str, max_samples: int | None) -> list[str]:
    scenes: list[str] = []
    for shard in shard_paths(data_dir, file_key=file_key):
        scenes += read_shard(shard, [SCENE_COLUMN]).column(SCENE_COLUMN).to_pylist()
        if max_samples is not None and len(scenes) >= max_samples:
            return scenes[:max_samples]
    return scenes


def data_identity(data_dir: Path, max_samples: int | None = None, *, with_stop: bool = False) -> DataIdentity:
    """The identity of the first ``max_samples`` decisions of ``data_dir`` (the order training
    and evaluation read them in), from the manifest and the shards' ``scene_id`` column;
    ``with_stop`` adds the scenes of the first ``max_samples`` stop samples (SFT trains on
    both). ``samples`` counts the navigation decisions."""
    data_dir = Path(data_dir)
    manifest = read_manifest(data_dir)
    scenes = _scenes(data_dir, "file", max_samples)
    stop = _scenes(data_dir, STOP_FILE_KEY, max_samples) if with_stop else []
    unique = sorted(set(scenes) | set(stop))
    return DataIdentity(str(data_dir.resolve()), _splits(manifest, unique), unique, len(scenes))


def _record_from(obj: dict[str, Any]) -> TrainingRecord:
    base = obj.get("base")
    return TrainingRecord(obj["stage"], DataIdentity(**obj["data"]), _record_from(base) if base else None,
                          list(obj.get("scene_ids", [])))


def read_training_record(model_dir: Path) -> TrainingRecord | None:
    """The checkpoint's training record, or None (a base model, or one trained elsewhere)."""
    path = Path(model_dir) / TRAINING_DATA
    if not path.is_file():
        return None
    try:
        return _record_from(json.loads(path.read_text(encoding="utf-8")))
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a training-data record: {exc}") from None


def record_training_data(run_dir: Path, stage: str, data: Path, max_samples: int | None,
                         base_model: Path, *, with_stop: bool = False) -> TrainingRecord:
    """Write the run's :data:`TRAINING_DATA` into ``run_dir`` and, when there is one,
    ``run_dir/merged`` (the checkpoint evaluations and the next stage load)."""
    run_dir = Path(run_dir)
    ident = data_identity(data, max_samples, with_stop=with_stop)
    base = read_training_record(base_model)
    scenes = sorted(set(ident.scene_ids) | set(base.scene_ids if base else []))
    record = TrainingRecord(stage, ident, base, scenes)
    text = json.dumps(asdict(record), indent=2)
    for where in (run_dir, run_dir / "merged"):
        if where.is_dir():
            (where / TRAINING_DATA).write_text(text + "\n", encoding="utf-8")
    return record


def shared_scenes(scored: DataIdentity, model_dir: Path) -> list[str] | None:
    """Scenes of ``scored`` the model was trained on; None when the model records no
    training data (nothing can be said)."""
    record = read_training_record(model_dir)
    if record is None:
        return None
    return sorted(set(scored.scene_ids) & set(record.scene_ids))
