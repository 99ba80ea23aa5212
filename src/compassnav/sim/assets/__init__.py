"""Artist-made furniture from the installed Sweet Home 3D catalogs (issue 19).

The door: :func:`read_catalogs` reads every ``.sh3f`` archive (Debian's
``sweethome3d-furniture``) into :class:`CatalogModel` entries with their licences and a
digest of the archives; :func:`load_model` loads one model from its archive with
trimesh, sized in metres and in the project's z-up frame (front towards +x);
:func:`to_scene_mesh` places it as a :class:`~compassnav.sim.mesh.SceneMesh`;
:func:`load_catalog_map` reads the reviewed map to goal categories and distractors;
:func:`attribution_lines` credits the models shown; :class:`AssetLibrary` holds the
mapped models (loaded once) and names the asset source for manifests;
:func:`contact_sheet` renders models for review. Everything wrong with a file raises :class:`AssetError` naming it.
"""

from compassnav.sim.assets.attribution import Attribution, attribution, attribution_lines
from compassnav.sim.assets.catalog import (
    Catalog,
    CatalogInfo,
    CatalogModel,
    SkippedEntry,
    catalogs_installed,
    file_digest,
    read_catalog,
    read_catalogs,
)
from compassnav.sim.assets.config import AssetConfig
from compassnav.sim.assets.errors import AssetError
from compassnav.sim.assets.flatten import to_scene_mesh, vertex_colors
from compassnav.sim.assets.library import AssetLibrary, AssetSource
from compassnav.sim.assets.licence import LICENCES, CatalogLicence, Licence, read_catalog_licences
from compassnav.sim.assets.loader import AssetMesh, MeshPart, MissingTextures, load_model
from compassnav.sim.assets.mapping import CatalogMap, MapEntry, load_catalog_map, parse_catalog_map
from compassnav.sim.assets.properties import indexed, parse_properties
from compassnav.sim.assets.review import SheetLayout, contact_sheet

__all__ = [
    "LICENCES",
    "AssetConfig",
    "AssetError",
    "AssetLibrary",
    "AssetMesh",
    "AssetSource",
    "Attribution",
    "Catalog",
    "CatalogInfo",
    "CatalogLicence",
    "CatalogMap",
    "CatalogModel",
    "Licence",
    "MapEntry",
    "MeshPart",
    "MissingTextures",
    "SheetLayout",
    "SkippedEntry",
    "attribution",
    "attribution_lines",
    "catalogs_installed",
    "contact_sheet",
    "file_digest",
    "indexed",
    "load_catalog_map",
    "load_model",
    "parse_catalog_map",
    "parse_properties",
    "read_catalog",
    "read_catalog_licences",
    "read_catalogs",
    "to_scene_mesh",
    "vertex_colors",
]
