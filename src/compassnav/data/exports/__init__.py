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

Every export carries the dataset's credits (:mod:`compassnav.sim.assets.credits`): a card
(``README.md``) with the attribution section and ``ATTRIBUTION.md`` inside the directory,
or, for EasyR1 (whose directory holds nothing but shards), in the shards' metadata and
beside the directory (``<out>.ATTRIBUTION.md``).
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from compassnav.data.exports import easyr1, hf, llamafactory, public, verl
from compassnav.data.exports.common import (
    CARD,
    ExportError,
    ExportReport,
    attribution_text,
    card_text,
)
from compassnav.data.exports.staging import OutDirError, check_overlap, resolve_target, staged
from compassnav.data.lock import exclusive
from compassnav.data.manifest import read_manifest, verify_shards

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


def export(data_dir: str | Path, fmt: str, out: str | Path, overwrite: bool = False,
           verify: bool = True) -> ExportReport:
    """Write ``data_dir`` as ``fmt`` under ``out`` and check it loads; returns what was written.

    Refuses unfinished runs and empty datasets (a partial export would look complete),
    shards that do not match the manifest's sha256 (unless ``verify`` is False), a dataset
    furnished from catalogs other than the installed ones (its credits would be wrong) or
    whose attribution of the catalog models it shows is missing or incomplete, an
    ``out`` that overlaps the dataset, and an ``out`` that is neither empty nor a previous
    export (:mod:`.staging`; a previous one only with ``overwrite``). ``out`` is locked
    for the export; it appears only once the export loads, so a failure leaves nothing
    that looks like a valid export.
    """
    module = _module(fmt)
    data_dir, out = Path(data_dir), Path(out)
    try:
        check_overlap(out, data_dir)  # before the lock: its file must not land in the dataset
    except OutDirError as exc:
        raise ExportError(str(exc)) from None
    with exclusive(out, "export"):
        manifest = read_manifest(data_dir)
        if manifest.get("status") != "complete":
            raise ExportError(f"{str(data_dir)!r} is an unfinished run ({manifest.get('status')}); resume it first")
        from compassnav.sim.assets.source import check_installed_source  # noqa: PLC0415  (the catalogs, on export)

        mix = check_installed_source((manifest.get("environment") or {}).get("asset_source"))
        if mix:
            raise ExportError(f"cannot export {str(data_dir)!r}: {mix} (install the catalogs it was made with)")
        from compassnav.sim.assets.credits import ATTRIBUTION_FILE, missing_credits  # noqa: PLC0415

        unlisted = missing_credits(manifest, data_dir)
        if unlisted:  # a CC BY model must never appear without its credit
            raise ExportError(f"cannot export {str(data_dir)!r}: {unlisted}")
        samples = manifest["counts"].get("samples")
        if not samples:
            raise ExportError(f"{str(data_dir)!r} has no samples: nothing to export")
        try:
            target = resolve_target(out, data_dir, overwrite)
        except OutDirError as exc:
            raise ExportError(str(exc)) from None
        if verify:
            verify_shards(data_dir)
        info = {"format": fmt, "source": str(data_dir.resolve()), "rows": samples}
        inside = getattr(module, "CARD_INSIDE", True)
        credits = attribution_text(manifest)
        with staged(target, info, None if inside else {ATTRIBUTION_FILE: credits}) as staging:
            files = module.write(data_dir, staging)
            if inside:  # the card (hf writes its own) and the credits, copied from the dataset
                if CARD not in files:
                    (staging / CARD).write_text(card_text(manifest, fmt), encoding="utf-8")
                    files.append(CARD)
                (staging / ATTRIBUTION_FILE).write_text(credits, encoding="utf-8")
                files.append(ATTRIBUTION_FILE)
            rows = module.check(staging)
            if rows != samples:
                raise ExportError(f"export has {rows} rows but the dataset has {samples}")
    return ExportReport(fmt, out, rows, files)


def check_export(out: str | Path, fmt: str) -> int:
    """Load an export as its framework does, enforce its structural rules; return the row count."""
    return _module(fmt).check(Path(out))


__all__ = ["FORMATS", "ExportError", "ExportReport", "check_export", "export"]
