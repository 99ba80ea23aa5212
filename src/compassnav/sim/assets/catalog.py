"""The installed Sweet Home 3D furniture catalogs, read into typed entries.

Why: issue 19 furnishes houses from artist-made, textured models. Each ``.sh3f`` file is
a zip archive with a ``PluginFurnitureCatalog.properties`` describing its pieces
(``name#N``, ``category#N``, ``model#N``, ``width#N`` / ``depth#N`` / ``height#N`` in
centimetres, ``creator#N``, ``modelRotation#N``, ``doorOrWindow#N``) and the OBJ / MTL /
texture files they point to. A whole archive that cannot be read is an error naming it
(a house built without it would silently differ); a single bad entry is skipped and
counted in :attr:`Catalog.skipped`. The digest of the archives' bytes identifies the
asset source for manifests.
"""

from __future__ import annotations

import hashlib
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from compassnav.sim.assets.config import AssetConfig
from compassnav.sim.assets.errors import AssetError
from compassnav.sim.assets.licence import CatalogLicence, read_catalog_licences
from compassnav.sim.assets.properties import indexed, parse_properties

PROPERTIES_MEMBER = "PluginFurnitureCatalog.properties"
"""The archive member holding the catalog (the translations ``_xx.properties`` are unused)."""

CM = 0.01  # metres per centimetre: catalog sizes are in cm
_REQUIRED = ("id", "name", "category", "model", "width", "depth", "height")
_HASH_CHUNK = 1 << 20


@dataclass(frozen=True)
class CatalogModel:
    """One piece of furniture as its catalog describes it.

    Sizes are the catalog's, in metres, along Sweet Home 3D's axes: ``width`` left to
    right as seen from the front, ``depth`` front to back, ``height`` floor to top.
    ``model_rotation`` is the 3x3 row-major matrix (9 numbers) Sweet Home 3D applies to
    the OBJ before sizing it, or None. ``member`` is the OBJ's path inside the archive.
    """

    catalog: str
    index: int
    id: str
    name: str
    category: str
    member: str
    width: float
    depth: float
    height: float
    elevation: float
    creator: str
    model_rotation: tuple[float, ...] | None
    door_or_window: bool
    movable: bool
    tags: str
    licence_member: str | None

    @property
    def size_m(self) -> tuple[float, float, float]:
        """(depth, width, height) in metres: the project's order (``Spec.size_min``),
        depth along the direction the piece faces."""
        return (self.depth, self.width, self.height)


@dataclass(frozen=True)
class SkippedEntry:
    """A catalog entry left out, and why."""

    catalog: str
    index: int
    reason: str


@dataclass(frozen=True)
class CatalogInfo:
    """One ``.sh3f`` archive: its stem (``Scopia``), title, licence and byte digest."""

    stem: str
    path: Path
    title: str
    version: str
    licence: CatalogLicence
    digest: str


@dataclass(frozen=True)
class Catalog:
    """All installed catalogs: their models, the entries skipped, and one digest."""

    infos: dict[str, CatalogInfo]
    models: tuple[CatalogModel, ...]
    skipped: tuple[SkippedEntry, ...]

    @property
    def digest(self) -> str:
        """sha256 over the archives' names and byte digests: the asset source's identity."""
        h = hashlib.sha256()
        for stem in sorted(self.infos):
            h.update(f"{stem}:{self.infos[stem].digest}\n".encode())
        return h.hexdigest()

    def by_id(self) -> dict[str, CatalogModel]:
        return {m.id: m for m in self.models}

    def info(self, model: CatalogModel) -> CatalogInfo:
        return self.infos[model.catalog]


def file_digest(path: Path) -> str:
    """sha256 of a file's bytes, read in chunks."""
    h = hashlib.sha256()
    try:
        with path.open("rb") as f:
            while chunk := f.read(_HASH_CHUNK):
                h.update(chunk)
    except OSError as e:
        raise AssetError(str(path), f"cannot read ({e.strerror or e})") from e
    return h.hexdigest()


def _number(fields: dict[str, str], key: str, default: float | None = None) -> float:
    raw = fields.get(key)
    if raw is None or not raw.strip():
        if default is None:
            raise ValueError(f"no {key}")
        return default
    value = float(raw)
    if not math.isfinite(value):
        raise ValueError(f"{key}={raw!r} is not finite")
    return value


def _rotation(raw: str | None) -> tuple[float, ...] | None:
    if raw is None or not raw.strip():
        return None
    values = tuple(float(v) for v in raw.split())
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"modelRotation {raw!r} is not 9 finite numbers")
    return values


def _licence_files(names: set[str]) -> dict[str, str]:
    """Folder -> the licence file in it (Blend Swap ships one beside each model's OBJ)."""
    out: dict[str, str] = {}
    for name in sorted(names):
        path = PurePosixPath(name)
        if "license" in path.name.lower() and len(path.parts) > 1:
            out.setdefault(str(path.parent), name)
    return out


def _entry(stem: str, index: int, fields: dict[str, str], names: set[str], licence_files: dict[str, str]) -> CatalogModel:
    missing = [k for k in _REQUIRED if not fields.get(k, "").strip()]
    if missing:
        raise ValueError("missing " + ", ".join(missing))
    member = fields["model"].strip().lstrip("/")
    if member not in names:
        raise ValueError(f"model {member} is not in the archive")
    width, depth, height = (_number(fields, k) * CM for k in ("width", "depth", "height"))
    if min(width, depth, height) <= 0:
        raise ValueError(f"size {width} x {depth} x {height} m is not positive")
    return CatalogModel(
        catalog=stem, index=index, id=fields["id"].strip(), name=fields["name"].strip(),
        category=fields["category"].strip(), member=member, width=width, depth=depth, height=height,
        elevation=_number(fields, "elevation", 0.0) * CM, creator=fields.get("creator", "").strip(),
        model_rotation=_rotation(fields.get("modelRotation")),
        door_or_window=fields.get("doorOrWindow", "false").strip().lower() == "true",
        movable=fields.get("movable", "true").strip().lower() == "true",
        tags=fields.get("tags", "").strip(), licence_member=licence_files.get(str(PurePosixPath(member).parent)),
    )  # fmt: skip


def read_catalog(path: Path, licence: CatalogLicence) -> tuple[CatalogInfo, list[CatalogModel], list[SkippedEntry]]:
    """One archive's info, entries and skipped entries; an unreadable archive raises."""
    digest = file_digest(path)
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if PROPERTIES_MEMBER not in names:
                raise AssetError(str(path), f"no {PROPERTIES_MEMBER} in the archive")
            data = archive.read(PROPERTIES_MEMBER)
    except (zipfile.BadZipFile, EOFError) as e:
        raise AssetError(str(path), f"not a readable zip archive ({e})") from e
    except OSError as e:
        raise AssetError(str(path), f"cannot read ({e.strerror or e})") from e
    props = parse_properties(data, f"{path}!/{PROPERTIES_MEMBER}")
    stem = path.stem
    models: list[CatalogModel] = []
    skipped: list[SkippedEntry] = []
    licence_files = _licence_files(names)
    for index, fields in indexed(props).items():
        if "id" not in fields and "name" not in fields and "model" not in fields:
            continue  # a stray indexed key (Scopia has a ``dropOnTopElevation#-1`` typo line)
        try:
            models.append(_entry(stem, index, fields, names, licence_files))
        except ValueError as e:
            skipped.append(SkippedEntry(stem, index, str(e)))
    info = CatalogInfo(stem, path, props.get("name", stem), props.get("version", ""), licence, digest)
    return info, models, skipped


def catalogs_installed(config: AssetConfig | None = None) -> bool:
    """Whether any ``.sh3f`` catalog is installed (else houses keep their primitives)."""
    config = config or AssetConfig()
    return config.catalog_dir.is_dir() and any(config.catalog_dir.glob("*.sh3f"))


def read_catalogs(config: AssetConfig | None = None) -> Catalog:
    """Every ``*.sh3f`` under ``config.catalog_dir``, in name order, with its licence.

    Raises :class:`AssetError` naming the folder when none is installed, the copyright
    file when it lacks a catalog's licence, or the archive that cannot be read.
    """
    config = config or AssetConfig()
    paths = sorted(config.catalog_dir.glob("*.sh3f")) if config.catalog_dir.is_dir() else []
    if not paths:
        raise AssetError(str(config.catalog_dir), "no *.sh3f furniture catalog installed "
                         "(Debian: apt-get install sweethome3d-furniture)")  # fmt: skip
    licences = read_catalog_licences(config.copyright_file)
    infos: dict[str, CatalogInfo] = {}
    models: list[CatalogModel] = []
    skipped: list[SkippedEntry] = []
    for path in paths:
        if path.stem not in licences:
            raise AssetError(str(config.copyright_file), f"no licence paragraph for {path.stem}/*")
        info, found, left = read_catalog(path, licences[path.stem])
        infos[info.stem] = info
        models.extend(found)
        skipped.extend(left)
    return Catalog(infos, tuple(models), tuple(skipped))
