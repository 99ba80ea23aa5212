"""Where an export is written: a staging directory, swapped into place only once it loads.

Why: ``--overwrite`` used to ``rmtree`` whatever ``--out`` named (another dataset, a home
directory) and a failed export left a half-written directory that looked like a valid
one. Now an export is written into a staging directory beside ``--out``, checked there,
and renamed into place; a failure removes the staging directory and leaves ``--out`` as
it was. An existing ``--out`` is replaced only when it is empty or a previous export:
export writes a marker file beside it (beside, because EasyR1 reads a directory that holds
nothing but its shards) and a Compass-Data dataset (it has a manifest) is never one. A
symlinked ``--out`` is followed: the export replaces its target, the link stays.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from compassnav.data.manifest import MANIFEST

MARKER_SUFFIX = ".compassnav-export.json"
STAGING_INFIX = ".export-staging-"


class OutDirError(ValueError):
    """``--out`` cannot be used for this export (one-line message)."""


def marker_path(target: Path) -> Path:
    return target.parent / f".{target.name}{MARKER_SUFFIX}"


def is_previous_export(target: Path) -> bool:
    """``target`` was written by export: its marker is beside it and it is no dataset."""
    return marker_path(target).is_file() and not (target / MANIFEST).exists()


def check_overlap(out: Path, data_dir: Path) -> Path:
    """The real path of ``out``, refused when it holds or lies inside the dataset."""
    if out.is_symlink() and not out.exists():
        raise OutDirError(f"export path {str(out)!r} is a dangling symbolic link")
    target, src = out.resolve(), data_dir.resolve()
    if target == src or target.is_relative_to(src) or src.is_relative_to(target):
        raise OutDirError(f"export directory {str(out)!r} overlaps the dataset {str(data_dir)!r}; choose a separate --out")
    return target


def resolve_target(out: Path, data_dir: Path, overwrite: bool) -> Path:
    """The real directory the export will occupy; refuses overlap with the dataset, a
    non-directory, and a non-empty directory that is not a previous export (or is one
    without ``overwrite``)."""
    target = check_overlap(out, data_dir)
    if target.exists() and not target.is_dir():
        raise OutDirError(f"export path {str(out)!r} exists and is not a directory")
    if target.is_dir() and any(target.iterdir()):
        if (target / MANIFEST).exists():
            raise OutDirError(f"export directory {str(out)!r} holds a Compass-Data dataset; refusing to replace it")
        if not is_previous_export(target):
            raise OutDirError(f"export directory {str(out)!r} is not empty and is not a previous compassnav export; "
                              "refusing to replace it (choose an empty or new --out)")
        if not overwrite:
            raise OutDirError(f"export directory {str(out)!r} is not empty: it holds a previous export (pass --overwrite to replace it)")
    return target


def _remove_stale_staging(target: Path) -> None:
    """Staging directories of killed exports to this target (ours by name)."""
    prefix = f".{target.name}{STAGING_INFIX}"
    for p in target.parent.glob(f"{prefix}*"):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)


def beside_path(target: Path, name: str) -> Path:
    """A file an export keeps beside its directory (``<out>.ATTRIBUTION.md``)."""
    return target.parent / f"{target.name}.{name}"


@contextmanager
def staged(target: Path, info: dict, beside: dict[str, str] | None = None) -> Iterator[Path]:
    """Yield a staging directory; on normal exit it replaces ``target`` (and the marker
    records ``info``, each ``beside`` name -> text is written at :func:`beside_path`), on
    any exception it is removed and ``target`` is untouched."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_staging(target)
        staging = target.parent / f".{target.name}{STAGING_INFIX}{os.getpid()}"
        staging.mkdir()
    except OSError as exc:
        raise OutDirError(f"cannot create export directory {str(target)!r}: {exc.strerror or exc}") from None
    try:
        yield staging
        for name, text in (beside or {}).items():
            beside_path(target, name).write_text(text, encoding="utf-8")
        marker_path(target).write_text(json.dumps(info, indent=1) + "\n")
        old = None
        if target.exists():
            old = target.parent / f".{target.name}{STAGING_INFIX}old-{os.getpid()}"
            os.rename(target, old)
        os.rename(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
