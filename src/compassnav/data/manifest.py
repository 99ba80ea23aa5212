"""Reading a Compass-Data directory safely: a strict manifest, verified shards.

Why a module of its own: every reader (``export``, ``stats``, ``--resume``) must refuse a
damaged dataset the same way, with one line naming the file and the problem, instead of
exporting garbage or crashing with a ``KeyError``. So the manifest is parsed as strict
JSON (no duplicate keys, no ``NaN``/``Infinity``), its structure is checked before any
value is used, shard entries must be plain file names inside the dataset (listed once),
and :func:`verify_shards` streams every shard through sha256 before a reader decodes it.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from compassnav.data.schema import RFTSample, row_to_sample
from compassnav.data.stop_samples import StopSample, row_to_stop

MANIFEST = "manifest.json"
HASH_CHUNK_BYTES = 1 << 20
"""Read size of the streaming sha256 (memory stays bounded whatever the shard size)."""
SHA256_HEX = re.compile(r"[0-9a-f]{64}")
REQUIRED_KEYS = {"kind": str, "status": str, "num_units": int, "shards": list, "counts": dict}
"""Top-level manifest keys every reader relies on, with their JSON types."""
SHARD_KEYS = {"group": int, "units": list, "rows": int, "unit_stats": list}
SHARD_FILES = (("file", "sha256"), ("stop_file", "stop_sha256"))
"""A shard entry's files and their digests: the samples' shard and the group's stop-sample
shard (:mod:`compassnav.data.stop_samples`; absent when the group has none)."""
READ_BATCH_ROWS = 256
RUN_KEYS = ("last_run",)
"""Manifest keys describing one session (timing, host): ignored by resume and digests."""


class DatasetError(ValueError):
    """A dataset directory is damaged or not a Compass-Data directory (one-line message)."""


def _refuse_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


def strict_json(text: str | bytes) -> Any:
    """``json.loads`` that refuses duplicate keys and ``NaN``/``Infinity`` (RFC 8259 JSON:
    what another tool reading the file would accept)."""
    return json.loads(text, object_pairs_hook=_refuse_duplicates, parse_constant=_refuse_constant)


def is_plain_name(name: str) -> bool:
    """A file name that stays inside its directory: no separators, not ``.``/``..``."""
    return bool(name) and name not in (".", "..") and "/" not in name and "\\" not in name and "\0" not in name


def validate_manifest(manifest: Any, where: str) -> dict[str, Any]:
    """Check the structure readers rely on; raise :class:`DatasetError` naming the problem."""
    if not isinstance(manifest, dict):
        raise DatasetError(f"{where}: the manifest is not a JSON object")
    for key, typ in REQUIRED_KEYS.items():
        if key not in manifest:
            raise DatasetError(f"{where}: the manifest has no {key!r} (incomplete or not a Compass-Data manifest)")
        if not isinstance(manifest[key], typ) or isinstance(manifest[key], bool):
            raise DatasetError(f"{where}: manifest {key!r} must be a JSON {typ.__name__}")
    files: set[str] = set()
    groups: set[int] = set()
    for n, shard in enumerate(manifest["shards"]):
        if not isinstance(shard, dict) or any(not isinstance(shard.get(k), t) for k, t in SHARD_KEYS.items()):
            raise DatasetError(f"{where}: shard entry {n} lacks one of {sorted(SHARD_KEYS)}")
        if shard["group"] in groups:
            raise DatasetError(f"{where}: shard group {shard['group']} is listed twice")
        groups.add(shard["group"])
        for file_key, sha_key in SHARD_FILES:
            name = shard.get(file_key)
            if name is None:
                continue
            if not isinstance(name, str) or not is_plain_name(name):
                raise DatasetError(f"{where}: shard entry {n} names {name!r}, not a plain file name inside the dataset")
            if name in files:
                raise DatasetError(f"{where}: shard {name!r} is listed twice")
            if not isinstance(shard.get(sha_key), str) or not SHA256_HEX.fullmatch(shard[sha_key]):
                raise DatasetError(f"{where}: shard {name!r} has no valid {sha_key} in the manifest")
            files.add(name)
    return manifest


def read_manifest(data_dir: str | Path) -> dict[str, Any]:
    """The validated manifest of ``data_dir`` (:class:`DatasetError` when damaged)."""
    path = Path(data_dir) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{str(data_dir)!r} is not a Compass-Data directory (no {MANIFEST})")
    try:
        manifest = strict_json(path.read_bytes())
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, duplicates, NaN, bad UTF-8
        raise DatasetError(f"{str(path)!r} is not valid strict JSON: {exc}") from None
    return validate_manifest(manifest, repr(str(path)))


def sha256_file(path: Path) -> str:
    """sha256 of a file, read in :data:`HASH_CHUNK_BYTES` chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(HASH_CHUNK_BYTES), b""):
            h.update(chunk)
    return h.hexdigest()


def shard_paths(data_dir: str | Path, verify: bool = False, file_key: str = "file") -> list[Path]:
    """The dataset's shard files in unit order; ``verify`` checks each sha256 first.
    ``file_key="stop_file"``: the stop-sample shards instead of the samples'."""
    manifest = read_manifest(data_dir)
    sha_key = dict(SHARD_FILES)[file_key]
    paths = []
    for shard in sorted(manifest["shards"], key=lambda s: s["group"]):
        if not shard.get(file_key):
            continue
        p = Path(data_dir) / shard[file_key]
        if not p.is_file():
            raise DatasetError(f"shard {str(p)!r} listed in the manifest is missing")
        if verify and sha256_file(p) != shard[sha_key]:
            raise DatasetError(f"shard {str(p)!r} does not match its sha256 in the manifest (damaged or modified)")
        paths.append(p)
    return paths


def verify_shards(data_dir: str | Path) -> list[Path]:
    """Every shard checked against the manifest (streaming sha256): what readers call
    before decoding, so a flipped byte is refused instead of exported. The stop-sample
    shards are verified too; the samples' shards are returned."""
    shard_paths(data_dir, verify=True, file_key="stop_file")
    return shard_paths(data_dir, verify=True)


def read_shard(path: Path, columns: list[str] | None = None) -> pa.Table:
    """One shard as a table; an unreadable file is a :class:`DatasetError` naming it."""
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowException, OSError) as exc:
        raise DatasetError(f"shard {str(path)!r} is not readable parquet: {exc}") from None


def load_table(data_dir: str | Path) -> pa.Table:
    paths = shard_paths(data_dir)
    if not paths:
        from compassnav.data.schema import arrow_schema  # noqa: PLC0415

        return arrow_schema(read_manifest(data_dir)["kind"]).empty_table()
    return pa.concat_tables([read_shard(p) for p in paths])


def iter_samples(data_dir: str | Path, verify: bool = True) -> Iterator[RFTSample]:
    """Every sample of a dataset directory, in unit order, validated. The one reader of
    samples: training, offline evaluation and the exports all go through it, so by default
    every shard is checked against the manifest's sha256 before the first is decoded (a
    tampered shard is refused, not trained on). ``verify=False`` only where the caller
    has just verified (``export``) or was told not to (``--no-verify``)."""
    for p in shard_paths(data_dir, verify=verify):
        try:
            pf = pq.ParquetFile(p)
            for batch in pf.iter_batches(batch_size=READ_BATCH_ROWS):
                for row in batch.to_pylist():
                    yield row_to_sample(row)
        except (pa.ArrowException, OSError) as exc:
            raise DatasetError(f"shard {str(p)!r} is not readable parquet: {exc}") from None


def iter_stop_samples(data_dir: str | Path, verify: bool = True) -> Iterator[StopSample]:
    """Every stop sample of a dataset directory (none where it has no stop shards), in unit
    order, validated; shards checked against the manifest first, as :func:`iter_samples`."""
    for p in shard_paths(data_dir, verify=verify, file_key="stop_file"):
        try:
            for batch in pq.ParquetFile(p).iter_batches(batch_size=READ_BATCH_ROWS):
                for row in batch.to_pylist():
                    yield row_to_stop(row)
        except (pa.ArrowException, OSError) as exc:
            raise DatasetError(f"shard {str(p)!r} is not readable parquet: {exc}") from None


def differences(a: Any, b: Any, path: str) -> list[tuple[str, Any, Any]]:
    """Every leaf where two JSON values differ (``config.sim.renderer``), with both values
    there. Names the differing settings, so a resume error says which ones changed
    instead of printing two whole configs."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[tuple[str, Any, Any]] = []
        for key in [*b, *(k for k in a if k not in b)]:  # this run's order: "name" before "driver"
            out.extend(differences(a.get(key), b.get(key), f"{path}.{key}"))
        return out
    return [] if a == b else [(path, a, b)]


def manifest_digest(manifest: dict[str, Any]) -> str:
    """sha256 of a manifest without its :data:`RUN_KEYS`: equal for two runs that made
    the same dataset the same way, however long they took, on whichever host."""
    kept = {k: v for k, v in manifest.items() if k not in RUN_KEYS}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, allow_nan=False).encode()).hexdigest()
