"""Sharded, atomic, resumable parquet writer for Compass-Data.

Why this shape: a day-long generation run must survive a crash without lost or
duplicated samples, and the result must not depend on how many workers produced it.
So work is split into deterministic *units* (one unit = one episode with all its
backtracking branches, keyed by episode index), and shard ``g`` always holds units
``[g * units_per_shard, (g + 1) * units_per_shard)`` in unit order. A shard is written
only when all its units are done: to a temp file in the same directory, fsynced, then
``os.replace``d; the manifest (also written atomically) is updated after each shard and
lists the completed units. A rerun with ``resume=True`` skips completed units; units of
unfinished shards are simply regenerated (they are deterministic). The final files are
therefore byte-identical to an uninterrupted run with the same seed and config,
whatever the parallelism or the number of interruptions.

A group's stop samples (:mod:`compassnav.data.stop_samples`, GenData's Stop Agent data) go
to a shard of their own, ``stop-GGGGG-of-NNNNN.parquet``, written and verified like the
samples' shard and named in the same manifest entry (``stop_file``, ``stop_sha256``,
``stop_rows``), so the samples' shard is the same bytes with or without them.

What a run may touch: the manifest (written, ``in_progress``, before the first shard, so a
run killed or out of disk during its first shard can be resumed), the shards its manifest
lists, and its own temp files (:data:`TEMP_FILE`). Anything else in the directory, such
as a user's backup copy of a shard, is left alone. A unit that *failed* (``error``: a
transient cause such as a teacher outage) keeps its shard from counting as done:
``--resume`` runs that shard again, and the run is not ``complete`` until none fails.

Credits (:mod:`compassnav.sim.assets.credits`): each shard entry lists the catalog
``models`` its samples' scenes show, the manifest's ``attribution`` credits their union,
and ``ATTRIBUTION.md`` holds the same as Markdown, written atomically just *before* each
manifest (a kill between the two leaves it crediting at least what the manifest lists). A
resumed catalog dataset whose shard does not record its models regenerates that shard.

The manifest has three parts. The *identity* (:data:`IDENTITY_KEYS`: format, kind,
generator version, seed, units, config and the ``environment`` that produced the bytes)
must equal the resuming run's, or resume is refused. The *content* (shards with their
sha256 and per-unit stats, totals, filters, status) follows from the shards. The *run*
block (:data:`RUN_KEYS`: wall-clock time, timestamps, host, workers) describes one
session and differs between two runs of the same data: resume and
:func:`manifest_digest` ignore it.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import socket
import time
from dataclasses import asdict, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from compassnav.data import GENERATOR_VERSION
from compassnav.data.atomic import DiskFullError, fsync_write  # noqa: F401  (re-exported)
from compassnav.data.counts import Thresholds, count_samples
from compassnav.data.manifest import (  # noqa: F401  (re-exported: the readers' historical home)
    MANIFEST,
    RUN_KEYS,
    DatasetError,
    differences,
    iter_samples,
    load_table,
    manifest_digest,
    read_manifest,
    sha256_file,
    shard_paths,
    verify_shards,
)
from compassnav.data.schema import SCHEMA_VERSION, samples_to_table
from compassnav.data.stop_samples import STOP_KIND, stops_to_table
from compassnav.data.units import UnitResult, UnitStats, aggregate  # noqa: F401  (re-exported)

ATTRIBUTION_KEY, ATTRIBUTION_FILE = "attribution", "ATTRIBUTION.md"  # as sim.assets.credits names them
IDENTITY_KEYS = ("format", "kind", "generator_version", "seed", "num_units", "units_per_shard", "config", "environment")
"""Manifest keys a resumed run must match exactly (``environment`` only where recorded)."""
_SHOWN_CHARS = 200  # of a differing value in a resume error
_SHOWN_KEYS = 8  # differing keys named in a resume error
TEMP_FILE = re.compile(r"\.(manifest\.json|ATTRIBUTION\.md|(rft|sft|stop)-\d{5}-of-\d{5}\.parquet)\.\d+\.tmp")
"""The temp files :func:`~compassnav.data.atomic.fsync_write` makes (``.<final name>.<pid>.tmp``): the only
files besides the manifest and its shards a run deletes."""


class OutputDirError(RuntimeError):
    """The output directory cannot be used (non-empty without resume, unwritable, mismatched)."""


class DatasetWriter:
    """Collects :class:`UnitResult`s (in any order) and writes deterministic shards."""

    def __init__(
        self,
        out_dir: str | Path,
        *,
        num_units: int,
        seed: int,
        config: dict[str, Any],
        kind: str = "rft",
        units_per_shard: int = 8,
        resume: bool = False,
        extra: dict[str, Any] | None = None,
        environment: dict[str, Any] | None = None,
    ) -> None:
        """``environment`` (:func:`compassnav.data.provenance.environment`) joins the
        identity a resumed run must match; ``extra`` keys are added to the manifest
        as given; ``run`` (the ``last_run`` block) may be updated by the caller."""
        if num_units < 1:
            raise ValueError(f"num_units must be >= 1, got {num_units}")
        if units_per_shard < 1:
            raise ValueError(f"units_per_shard must be >= 1, got {units_per_shard}")
        self.out = Path(out_dir)
        self.kind = kind
        self.num_units = int(num_units)
        self.units_per_shard = int(units_per_shard)
        self.num_shards = -(-self.num_units // self.units_per_shard)
        self._header = {
            "format": SCHEMA_VERSION,
            "kind": kind,
            "generator_version": GENERATOR_VERSION,
            "seed": int(seed),
            "num_units": self.num_units,
            "units_per_shard": self.units_per_shard,
            "config": json.loads(json.dumps(config)),
        }
        if environment is not None:
            self._header["environment"] = json.loads(json.dumps(environment))
        self.thresholds = Thresholds.of_config(self._header["config"])
        self.extra = dict(extra or {})
        self.run: dict[str, Any] = {
            "hostname": socket.gethostname() or None,
            "started_utc": _utc_now(),
            "finished_utc": None,
            "seconds": None,
        }
        self._t0 = time.perf_counter()
        self._shards: dict[int, dict[str, Any]] = {}
        self._buffer: dict[int, UnitResult] = {}
        self._owned: set[str] = set()  # shard files the resumed manifest lists: ours to replace or delete
        self._prepare(resume)

    # ------------------------------------------------------------ setup / resume
    def _prepare(self, resume: bool) -> None:
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputDirError(f"cannot create output directory {str(self.out)!r}: {exc}") from exc
        if not os.access(self.out, os.W_OK):
            raise OutputDirError(f"output directory {str(self.out)!r} is not writable")
        for p in self.out.iterdir():  # temp files of a killed run: ours by their pattern only
            if TEMP_FILE.fullmatch(p.name) and p.is_file():
                p.unlink()
        entries = list(self.out.iterdir())
        manifest_path = self.out / MANIFEST
        if entries and not resume:
            raise OutputDirError(
                f"output directory {str(self.out)!r} is not empty; pass --resume to continue the run "
                "recorded there, or choose an empty directory"
            )
        if resume and entries and not manifest_path.exists():
            raise OutputDirError(f"cannot resume: {str(self.out)!r} is not empty but has no {MANIFEST}")
        if resume and manifest_path.exists():
            old = read_manifest(self.out)  # strict JSON, every key resume relies on
            self._check_identity(old)
            from compassnav.sim.assets.credits import is_catalog  # noqa: PLC0415  (the catalog package, lazily)

            credited = is_catalog((self._header.get("environment") or {}).get("asset_source"))
            for shard in old["shards"]:
                for key in ("file", "stop_file"):
                    if shard.get(key):
                        self._owned.add(shard[key])
                if any(st.get("error") for st in shard["unit_stats"]):
                    continue  # a failed unit: run the shard again
                if credited and not isinstance(shard.get("models"), list):
                    continue  # written before shards recorded their models: regenerate it to credit them
                if not _intact(self.out, shard, "file", "sha256") or not _intact(self.out, shard, "stop_file", "stop_sha256"):
                    continue  # missing or damaged: regenerate that group
                self._shards[int(shard["group"])] = shard
        self.write_manifest()  # before the first shard: a run killed during it can resume

    def _check_identity(self, old: dict[str, Any]) -> None:
        """Refuse to resume a dataset another generator version, seed, config or
        environment made: its shards would not be the ones this run writes."""
        old_version, new_version = old.get("generator_version"), self._header["generator_version"]
        if old_version != new_version:
            raise OutputDirError(
                f"cannot resume {str(self.out)!r}: it was made by generator version {old_version!r}, "
                f"this is {new_version!r}; generate into an empty directory"
            )
        from compassnav.sim.assets.source import mixed_sources  # noqa: PLC0415  (the catalog package, on resume only)

        mix = mixed_sources((old.get("environment") or {}).get("asset_source"),
                            (self._header.get("environment") or {}).get("asset_source"))
        if mix:
            raise OutputDirError(f"cannot resume {str(self.out)!r}: {mix}; generate into an empty directory")
        found = [d for key in IDENTITY_KEYS for d in differences(old.get(key), self._header.get(key), key)]
        if found:
            path, a, b = found[0]
            others = [p for p, _, _ in found[1:_SHOWN_KEYS]] + (["..."] if len(found) > _SHOWN_KEYS else [])
            raise OutputDirError(
                f"cannot resume {str(self.out)!r}: its {path} differs from this run's "
                f"({json.dumps(a)[:_SHOWN_CHARS]} vs {json.dumps(b)[:_SHOWN_CHARS]})"
                + (f"; also differing: {', '.join(others)}" if others else "")
            )

    @property
    def completed_units(self) -> list[int]:
        done: list[int] = []
        for g in sorted(self._shards):
            lo, hi = self._shards[g]["units"]
            done.extend(range(lo, hi))
        return done

    def pending_units(self) -> list[int]:
        done = set(self.completed_units)
        return [u for u in range(self.num_units) if u not in done]

    def group_of(self, unit: int) -> int:
        return unit // self.units_per_shard

    def _group_units(self, g: int) -> range:
        return range(g * self.units_per_shard, min((g + 1) * self.units_per_shard, self.num_units))

    # ------------------------------------------------------------ writing
    def add(self, result: UnitResult) -> None:
        """Buffer one unit's result; write its shard once every unit of the group is in."""
        u = result.unit
        if not 0 <= u < self.num_units:
            raise ValueError(f"unit {u} out of range 0..{self.num_units - 1}")
        g = self.group_of(u)
        if g in self._shards:
            raise ValueError(f"unit {u} was already written (shard group {g})")
        counted = count_samples(result.samples, self.thresholds)
        self._buffer[u] = replace(result, stats=replace(result.stats, **counted.as_dict()))
        if all(v in self._buffer for v in self._group_units(g)):
            self._write_group(g)

    def _write_group(self, g: int) -> None:
        units = list(self._group_units(g))
        results = [self._buffer.pop(u) for u in units]
        samples = [s for r in results for s in r.samples]
        name = f"{self.kind}-{g:05d}-of-{self.num_shards:05d}.parquet"
        entry: dict[str, Any] = {
            "group": g,
            "file": None,
            "units": [units[0], units[-1] + 1],
            "rows": len(samples),
            "sha256": None,
            "unit_stats": [asdict(r.stats) for r in results],
            # the catalog models of the scenes its samples were drawn in (the credits' source)
            "models": sorted({m for r in results if r.samples or r.stop_samples for m in r.models}),
        }
        if samples:
            entry["file"], entry["sha256"] = name, self._write_table(name, samples_to_table(samples, kind=self.kind))
        elif name in self._owned:  # an earlier attempt's shard of this group, now empty
            (self.out / name).unlink(missing_ok=True)
        stops = [s for r in results for s in r.stop_samples]
        stop_name = f"{STOP_KIND}-{g:05d}-of-{self.num_shards:05d}.parquet"
        if stops:  # the Stop Agent's samples: a shard set of their own, the RFT shard unchanged
            entry["stop_file"], entry["stop_rows"] = stop_name, len(stops)
            entry["stop_sha256"] = self._write_table(stop_name, stops_to_table(stops))
        elif stop_name in self._owned:
            (self.out / stop_name).unlink(missing_ok=True)
        self._shards[g] = entry
        self.write_manifest()

    def _write_table(self, name: str, table) -> str:
        """Write one shard atomically; returns its sha256."""
        sink = io.BytesIO()
        pq.write_table(table, sink, compression="zstd", row_group_size=256)
        data = sink.getvalue()
        fsync_write(self.out / name, data)
        return hashlib.sha256(data).hexdigest()

    def manifest(self) -> dict[str, Any]:
        shards = [self._shards[g] for g in sorted(self._shards)]
        stats = [s for sh in shards for s in sh["unit_stats"]]
        counts, filters = aggregate(stats)
        complete = len(self._shards) == self.num_shards and not counts["units_failed"]
        return {
            **self._header,
            "status": "complete" if complete else "in_progress",
            "counts": counts,
            "filters": filters,
            "completed_units": len(self.completed_units),
            "shards": shards,
            ATTRIBUTION_KEY: self.credits(shards),
            **self.extra,
            "last_run": dict(self.run),
        }

    def credits(self, shards: list[dict[str, Any]]) -> dict[str, Any]:
        """The ``attribution`` record of the models ``shards`` show."""
        from compassnav.sim.assets.credits import credits_record  # noqa: PLC0415

        source = (self._header.get("environment") or {}).get("asset_source")
        return credits_record(source, (m for sh in shards for m in sh.get("models", ())))

    def write_manifest(self) -> None:
        from compassnav.sim.assets.credits import attribution_markdown  # noqa: PLC0415

        manifest = self.manifest()
        data = json.dumps(manifest, indent=1, sort_keys=True, allow_nan=False).encode()
        # the credits first: a kill before the manifest leaves them covering at least what it lists
        fsync_write(self.out / ATTRIBUTION_FILE, attribution_markdown(manifest[ATTRIBUTION_KEY]).encode())
        fsync_write(self.out / MANIFEST, data)

    def close(self, allow_missing: bool = False) -> dict[str, Any]:
        """Write the manifest and return it. Buffered partial groups are dropped (a
        resumed run regenerates them); call after every pending unit was added, or with
        ``allow_missing`` after a run stopped early (its manifest stays ``in_progress``)."""
        self.run["finished_utc"] = _utc_now()
        self.run["seconds"] = round(time.perf_counter() - self._t0, 3)
        if self._buffer or allow_missing:
            missing = sorted(set(self.pending_units()) - set(self._buffer))
            self._buffer.clear()
            if missing and not allow_missing:
                self.write_manifest()
                raise RuntimeError(f"writer closed with {len(missing)} units missing (first: {missing[:5]})")
        self.write_manifest()
        return self.manifest()


def _intact(out: Path, shard: dict[str, Any], file_key: str, sha_key: str) -> bool:
    """A resumed shard entry's file (if it has one) is there with its recorded sha256."""
    name = shard.get(file_key)
    return not name or ((out / name).is_file() and sha256_file(out / name) == shard.get(sha_key))


def _utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")
