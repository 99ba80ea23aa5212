"""The mapped catalog models as one object for the house builder and the manifest.

Why: a house places dozens of pieces drawn from a few hundred models, and loading one
takes 0.1-2 s (OBJ parsing), so each model is loaded once per process and kept. The
library also says what a dataset's houses were furnished from (:class:`AssetSource`):
the catalogs' byte digest and the map's, which resume, evaluation and export compare so
houses from two asset sources never mix.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from importlib import resources

from compassnav.sim.assets.attribution import Attribution, attribution, attribution_lines
from compassnav.sim.assets.catalog import Catalog, CatalogModel, read_catalogs
from compassnav.sim.assets.config import AssetConfig
from compassnav.sim.assets.loader import AssetMesh, load_model
from compassnav.sim.assets.mapping import MAP_RESOURCE, CatalogMap, MapEntry, load_catalog_map

SOURCE_KIND = "sweethome3d"


@dataclass(frozen=True)
class AssetSource:
    """What furnished a house: the catalogs (stem -> version and sha256) and the map."""

    kind: str
    digest: str
    catalogs: dict[str, tuple[str, str]]
    map_digest: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready, for the dataset manifest."""
        return {
            "kind": self.kind,
            "digest": self.digest,
            "map_digest": self.map_digest,
            "catalogs": {stem: {"version": v, "sha256": d} for stem, (v, d) in sorted(self.catalogs.items())},
        }


def map_digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass
class AssetLibrary:
    """The installed catalogs with the reviewed map; :meth:`mesh` loads and keeps models.

    Mapped models are loaded with ``missing_textures="diffuse"``: the review saw them so
    (a texture the Debian archive lacks is drawn in its MTL colour), and the set of such
    models is part of the catalog bytes the digest covers.
    """

    catalog: Catalog
    cmap: CatalogMap
    map_text_digest: str
    _models: dict[str, CatalogModel] = field(init=False, repr=False)
    _meshes: dict[str, AssetMesh] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self._models = self.cmap.models(self.catalog)

    @staticmethod
    def installed(config: AssetConfig | None = None) -> AssetLibrary:
        """The library of the installed catalogs and the shipped map (raises
        :class:`~compassnav.sim.assets.errors.AssetError` where they are unusable)."""
        text = resources.files("compassnav.sim.assets").joinpath(MAP_RESOURCE).read_text(encoding="utf-8")
        return AssetLibrary(read_catalogs(config), load_catalog_map(), map_digest(text))

    def model(self, model_id: str) -> CatalogModel:
        return self._models[model_id]

    def mesh(self, model_id: str) -> AssetMesh:
        """The loaded model, from the cache after the first call."""
        if model_id not in self._meshes:
            model = self._models[model_id]
            self._meshes[model_id] = load_model(self.catalog.info(model).path, model, missing_textures="diffuse")
        return self._meshes[model_id]

    def goals(self, category: str, room: str | None = None) -> tuple[MapEntry, ...]:
        return tuple(e for e in self.cmap.goals(category) if room is None or room in e.rooms)

    def distractors(self, category: str, room: str | None = None) -> tuple[MapEntry, ...]:
        return self.cmap.distractors(category, room)

    def attribution_lines(self, model_ids: list[str]) -> list[str]:
        """Credits for the models a dataset, card or run shows (sorted, one per model)."""
        return attribution_lines(self.catalog, [self._models[i] for i in model_ids])

    def attributions(self, model_ids: list[str]) -> list[Attribution]:
        """Who made each model, in which catalog, under which licence (sorted by id, once
        each); an id the map does not hold raises ``KeyError`` naming it."""
        return [attribution(self.catalog, self._models[i]) for i in sorted(set(model_ids))]

    def source(self) -> AssetSource:
        infos = self.catalog.infos
        return AssetSource(SOURCE_KIND, self.catalog.digest,
                           {s: (i.version, i.digest) for s, i in infos.items()}, self.map_text_digest)  # fmt: skip
