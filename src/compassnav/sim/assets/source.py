"""Which asset source furnishes the houses: the config's choice, resolved on this machine.

Why: ``sim.house.furniture`` may say ``auto``, and what that means depends on whether the
catalogs are installed, so the config alone does not say what a house shows. Everything
that records or compares houses (the dataset manifest, an evaluation's config, resume)
asks :func:`asset_source_record` instead: the primitives, or the catalogs' and map's
digests with the models' level of detail (``sim.house.model_triangles``). The library is
read once per process and level of detail (:func:`furniture_library`), so every house a
worker builds shares the loaded models, which are also kept on disk
(:mod:`~compassnav.sim.assets.model_cache`) for the next process.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from compassnav.sim.assets.catalog import catalogs_installed
from compassnav.sim.assets.config import AssetConfig
from compassnav.sim.assets.errors import AssetError
from compassnav.sim.assets.library import AssetLibrary
from compassnav.sim.assets.model_cache import ModelCache

PRIMITIVES_KIND = "primitives"
PRIMITIVES_RECORD: dict[str, Any] = {"kind": PRIMITIVES_KIND}
"""The asset source of houses furnished with the procedural primitives."""
FURNITURE_CHOICES = ("auto", "catalog", "primitives")


def uses_catalog(furniture: str, config: AssetConfig | None = None) -> bool:
    """Whether ``furniture`` (``HouseConfig.furniture``) furnishes from the catalog here;
    ``catalog`` without the catalogs installed raises :class:`AssetError` naming the folder."""
    if furniture not in FURNITURE_CHOICES:
        raise ValueError(f"house.furniture={furniture!r}; expected one of {', '.join(FURNITURE_CHOICES)}")
    if furniture == PRIMITIVES_KIND:
        return False
    installed = catalogs_installed(config)
    if furniture == "catalog" and not installed:
        folder = (config or AssetConfig()).catalog_dir
        raise AssetError(str(folder), "house.furniture='catalog' but no Sweet Home 3D catalogs (*.sh3f) are "
                         "installed there (Debian: apt install sweethome3d-furniture), or choose 'auto' or 'primitives'")  # fmt: skip
    return installed


@lru_cache(maxsize=1)
def _installed_full_library() -> AssetLibrary:
    return AssetLibrary.installed(cache=ModelCache())


@lru_cache(maxsize=4)
def _installed_library(model_triangles: int | None) -> AssetLibrary:
    if model_triangles is None:
        return _installed_full_library()
    full = _installed_full_library()  # the catalogs are read (and their archives hashed) once a process
    return AssetLibrary(full.catalog, full.cmap, full.map_text_digest, model_triangles, full.cache)


def furniture_library(furniture: str, model_triangles: int | None) -> AssetLibrary | None:
    """The process's library for ``furniture`` with models of at most about
    ``model_triangles`` (``HouseConfig.model_triangles``; None: the full meshes), or None
    where the primitives furnish."""
    return _installed_library(model_triangles) if uses_catalog(furniture) else None


def asset_source_record(furniture: str, model_triangles: int | None) -> dict[str, Any]:
    """JSON-ready: what houses built with ``furniture`` and ``model_triangles`` are
    furnished from, for manifests and run configs (``{"kind": "primitives"}`` or
    ``AssetSource.as_dict()``)."""
    library = furniture_library(furniture, model_triangles)
    return dict(PRIMITIVES_RECORD) if library is None else library.source().as_dict()


def describe_source(record: object) -> str:
    """A short name for an asset-source record in an error message."""
    if isinstance(record, dict) and record.get("kind") == PRIMITIVES_KIND:
        return "the procedural primitives"
    if isinstance(record, dict) and isinstance(record.get("digest"), str):
        lod = record.get("lod")  # absent: the artists' full meshes
        detail = "" if lod is None else f", models simplified by {lod}"
        return f"the {record.get('kind')} catalogs (digest {record['digest'][:12]}{detail})"
    return "an unrecorded asset source" if record is None else f"asset source {record!r}"


def mixed_sources(old: object, new: object, new_name: str = "this run's") -> str | None:
    """Why two records may not share a dataset or a run (``None`` where they agree):
    houses from two asset sources look different, so their samples must not mix. A record
    without a source (``None``: written before sources were recorded, when the primitives
    were the only furniture) counts as the primitives."""
    old, new = (PRIMITIVES_RECORD if r is None else r for r in (old, new))
    if old == new:
        return None
    return (f"its houses were furnished from {describe_source(old)}, {new_name} from {describe_source(new)}; "
            "houses from two asset sources must not mix")


def check_installed_source(recorded: object) -> str | None:
    """Why a dataset recorded as furnished from ``recorded`` cannot be credited here
    (``None`` where it can): a catalog dataset needs the same catalogs and map installed,
    or an export would credit models it does not show (at any level of detail: who made a
    model does not depend on its triangles). The primitives need nothing."""
    if recorded is None or (isinstance(recorded, dict) and recorded.get("kind") == PRIMITIVES_KIND):
        return None
    if isinstance(recorded, dict):
        recorded = {k: v for k, v in recorded.items() if k != "lod"}
    return mixed_sources(recorded, asset_source_record("auto", None), "the installed ones are")
