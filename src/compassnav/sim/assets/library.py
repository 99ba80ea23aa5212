"""The mapped catalog models as one object for the house builder and the manifest.

Why: a house places dozens of pieces drawn from a few hundred models, and loading one
takes 0.1-2 s (OBJ parsing), plus as long again to simplify it to its level of detail
(:mod:`.lod`), so each model is made once, kept in memory for the process and on disk
for the next ones (:mod:`.model_cache`). The library also says what a dataset's houses
were furnished from (:class:`AssetSource`): the catalogs' byte digest, the map's and the
level of detail, which resume, evaluation and export compare so houses from two asset
sources never mix.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from typing import TypeVar

from compassnav.sim.assets.attribution import Attribution, attribution, attribution_lines
from compassnav.sim.assets.catalog import Catalog, CatalogModel, read_catalogs
from compassnav.sim.assets.config import AssetConfig
from compassnav.sim.assets.loader import AssetMesh, load_model
from compassnav.sim.assets.lod import lod_name, simplify
from compassnav.sim.assets.mapping import MAP_RESOURCE, CatalogMap, MapEntry, load_catalog_map
from compassnav.sim.assets.model_cache import ModelCache, cache_key

SOURCE_KIND = "sweethome3d"
T = TypeVar("T")


@dataclass(frozen=True)
class AssetSource:
    """What furnished a house: the catalogs (stem -> version and sha256), the map and the
    level of detail (:func:`~compassnav.sim.assets.lod.lod_name`; None: the full meshes)."""

    kind: str
    digest: str
    catalogs: dict[str, tuple[str, str]]
    map_digest: str
    lod: str | None = None

    def as_dict(self) -> dict[str, object]:
        """JSON-ready, for the dataset manifest (no ``lod`` key for the full meshes, as
        records written before levels of detail existed)."""
        out: dict[str, object] = {
            "kind": self.kind,
            "digest": self.digest,
            "map_digest": self.map_digest,
            "catalogs": {stem: {"version": v, "sha256": d} for stem, (v, d) in sorted(self.catalogs.items())},
        }
        if self.lod is not None:
            out["lod"] = self.lod
        return out


def map_digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass
class AssetLibrary:
    """The installed catalogs with the reviewed map; :meth:`mesh` loads and keeps models,
    each simplified to at most about ``max_triangles`` (None: the artist's full mesh).

    Mapped models are loaded with ``missing_textures="diffuse"``: the review saw them so
    (a texture the Debian archive lacks is drawn in its MTL colour), and the set of such
    models is part of the catalog bytes the digest covers. ``cache`` keeps made models on
    disk (None: in memory only).
    """

    catalog: Catalog
    cmap: CatalogMap
    map_text_digest: str
    max_triangles: int | None = None
    cache: ModelCache | None = None
    _models: dict[str, CatalogModel] = field(init=False, repr=False)
    _meshes: dict[tuple[str, int | None], AssetMesh] = field(default_factory=dict, init=False, repr=False)
    _lod: str | None = field(init=False, repr=False)
    _derived: dict[tuple, object] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self._models = self.cmap.models(self.catalog)
        self._lod = lod_name(self.max_triangles)

    @staticmethod
    def installed(config: AssetConfig | None = None, max_triangles: int | None = None,
                  cache: ModelCache | None = None) -> AssetLibrary:  # fmt: skip
        """The library of the installed catalogs and the shipped map (raises
        :class:`~compassnav.sim.assets.errors.AssetError` where they are unusable)."""
        text = resources.files("compassnav.sim.assets").joinpath(MAP_RESOURCE).read_text(encoding="utf-8")
        return AssetLibrary(read_catalogs(config), load_catalog_map(), map_digest(text), max_triangles, cache)

    def model(self, model_id: str) -> CatalogModel:
        return self._models[model_id]

    def mesh(self, model_id: str, at_most: int | None = None) -> AssetMesh:
        """The model at the library's level of detail, or at ``at_most`` triangles where
        that is fewer (a window needs fewer than a chair; with the full meshes, the full
        mesh): from memory after the first call, from the disk cache where another
        process made it."""
        budget = self.max_triangles if at_most is None or self.max_triangles is None else min(at_most, self.max_triangles)
        key_in_memory = (model_id, budget)
        if key_in_memory not in self._meshes:
            model = self._models[model_id]
            info = self.catalog.info(model)
            key = cache_key(info.digest, model, lod_name(budget))
            mesh = self.cache.get(key, model) if self.cache is not None else None
            if mesh is None:
                mesh = load_model(info.path, model, missing_textures="diffuse")
                if budget is not None:
                    mesh = simplify(mesh, budget)
                if self.cache is not None:
                    self.cache.put(key, mesh)
            self._meshes[key_in_memory] = mesh
        return self._meshes[key_in_memory]

    def derived(self, key: tuple, make: Callable[[], T]) -> T:
        """``make()``, made once per ``key`` and kept with the library: what the houses work
        out from a model (its footprint triangles, a window squashed into a wall) lives as
        long as the models it came from, and no longer."""
        if key not in self._derived:
            self._derived[key] = make()
        return self._derived[key]  # type: ignore[return-value]

    def goals(self, category: str, room: str | None = None) -> tuple[MapEntry, ...]:
        return tuple(e for e in self.cmap.goals(category) if room is None or room in e.rooms)

    def distractors(self, category: str, room: str | None = None) -> tuple[MapEntry, ...]:
        return self.cmap.distractors(category, room)

    def openings(self, kind: str, room: str | None = None) -> tuple[MapEntry, ...]:
        """The doors or windows (``kind``) the map sets in ``room``'s walls."""
        return self.cmap.openings_of(kind, room)

    def attribution_lines(self, model_ids: list[str]) -> list[str]:
        """Credits for the models a dataset, card or run shows (sorted, one per model)."""
        return attribution_lines(self.catalog, [self._models[i] for i in model_ids])

    def attributions(self, model_ids: list[str]) -> list[Attribution]:
        """Who made each model, in which catalog, under which licence (sorted by id, once
        each); an id the map does not hold raises ``KeyError`` naming it."""
        return [attribution(self.catalog, self._models[i]) for i in sorted(set(model_ids))]

    def source(self) -> AssetSource:
        infos = self.catalog.infos
        return AssetSource(SOURCE_KIND, self.catalog.digest, {s: (i.version, i.digest) for s, i in infos.items()},
                           self.map_text_digest, self._lod)  # fmt: skip
