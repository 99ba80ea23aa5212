"""Exports of a Compass-Data directory to the formats training frameworks read.

One module per format, each with ``write(data_dir, out) -> files`` and
``check(out) -> rows``; ``check`` loads the export back the way that framework loads it
(``datasets`` for parquet and json, LLaMA-Factory's ``dataset_info.json``, EasyR1's
directory rule, the authors' single-file loader) and enforces the structural rules the
framework relies on (one ``<image>`` per image, a ground truth the reward can read):

- ``hf``: :mod:`.hf`, a Hub dataset repository (parquet shards + dataset card);
- ``llamafactory``: :mod:`.llamafactory`, sharegpt json + ``dataset_info.json`` (SFT);
- ``easyr1``: :mod:`.easyr1`, ``problem`` / ``images`` / ``answer`` parquet (RL);
- ``verl``: :mod:`.verl`, verl's ``prompt`` / ``reward_model`` / ``extra_info`` parquet (RL);
- ``compassnav-public``: :mod:`.public`, the CompassNav authors' public layout.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from compassnav.data.exports import easyr1, hf, llamafactory, public, verl
from compassnav.data.exports.common import ExportError, ExportReport, prepare_out
from compassnav.data.writer import read_manifest

WRITERS: dict[str, ModuleType] = {
    "hf": hf,
    "llamafactory": llamafactory,
    "easyr1": easyr1,
    "verl": verl,
    "compassnav-public": public,
}
FORMATS = tuple(WRITERS)


def _module(fmt: str) -> ModuleType:
    if fmt not in WRITERS:
        raise ExportError(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    return WRITERS[fmt]


def export(data_dir: str | Path, fmt: str, out: str | Path, overwrite: bool = False) -> ExportReport:
    """Write ``data_dir`` as ``fmt`` under ``out`` and check it loads; returns what was written.

    Refuses unfinished runs (a partial export would look complete), an ``out`` that
    overlaps the dataset, and a non-empty ``out`` unless ``overwrite``.
    """
    module = _module(fmt)
    data_dir, out = Path(data_dir), Path(out)
    manifest = read_manifest(data_dir)
    if manifest.get("status") != "complete":
        raise ExportError(f"{str(data_dir)!r} is an unfinished run ({manifest.get('status')}); resume it first")
    prepare_out(out, overwrite, data_dir)
    files = module.write(data_dir, out)
    rows = module.check(out)
    if rows != manifest["counts"]["samples"]:
        raise ExportError(f"export has {rows} rows but the dataset has {manifest['counts']['samples']}")
    return ExportReport(fmt, out, rows, files)


def check_export(out: str | Path, fmt: str) -> int:
    """Load an export as its framework does, enforce its structural rules; return the row count."""
    return _module(fmt).check(Path(out))


__all__ = ["FORMATS", "ExportError", "ExportReport", "check_export", "export"]
