"""Load one catalog model: OBJ + MTL + textures from inside its ``.sh3f`` archive.

Why this boundary: Sweet Home 3D models are y-up, in arbitrary units, and face +z; the
project is z-up, in metres, and a piece faces +x (``procedural.furniture.Spec``: depth
along local x, width along local y). Sweet Home 3D applies ``modelRotation`` to the OBJ,
then scales the rotated bounding box to the catalog's width (x), height (y) and depth (z)
per axis; :func:`load_model` does the same and then maps Sweet Home 3D's (x, y, z) to the
project's (z, x, y), a rotation, so everything past this module is in the project's
frame: footprint centred on the origin, base on z = 0 (the catalog ``elevation`` is the
placer's business), front towards +x.

Files are read from the archive itself (no extraction, so no cache to go stale); a
missing MTL or texture, an unreadable image or an OBJ trimesh cannot parse is an
:class:`AssetError` naming ``archive!/member``.
"""

from __future__ import annotations

import io
import logging
import posixpath
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from PIL import Image

from compassnav.sim.assets.catalog import CatalogModel
from compassnav.sim.assets.errors import AssetError

# Sweet Home 3D (x right as seen from the front, y up, z towards the front) -> project
# (x towards the front, y right as seen from the front, z up): project = (z, x, y)
SH3D_TO_PROJECT = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_MIN_EXTENT = 1e-9  # a model flat along an axis keeps that axis unscaled

_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".tga", ".tif", ".tiff")

MissingTextures = Literal["error", "diffuse"]
"""What a texture the MTL names but the archive lacks does: ``error`` raises naming it;
``diffuse`` draws that material in its MTL diffuse colour, as Sweet Home 3D does, and
lists the file in :attr:`AssetMesh.missing_textures`. The Debian catalogs have such
models (absolute Windows paths, normal maps never shipped), so reviewed maps use it."""


@dataclass(frozen=True)
class MeshPart:
    """The triangles of one material, in the project frame (metres, z up).

    ``uv`` is per vertex with OpenGL's origin (bottom-left of ``texture``), or None for
    an untextured material; ``texture`` is (H, W, 3 or 4) uint8; ``color`` the MTL's
    diffuse colour; ``opacity`` its ``d``.
    """

    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32, unit
    uv: np.ndarray | None  # (V, 2) float32
    faces: np.ndarray  # (F, 3) uint32
    color: tuple[int, int, int]
    opacity: float
    texture: np.ndarray | None
    texture_name: str | None


@dataclass(frozen=True)
class AssetMesh:
    """A catalog model ready to place: its entry and its parts."""

    model: CatalogModel
    parts: tuple[MeshPart, ...]
    missing_textures: tuple[str, ...] = ()  # archive members the MTL names but lacks

    @property
    def num_triangles(self) -> int:
        return int(sum(len(p.faces) for p in self.parts))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min / max corner over all parts."""
        allpos = np.concatenate([p.positions for p in self.parts])
        return np.stack([allpos.min(axis=0), allpos.max(axis=0)])


class _ArchiveResolver:
    """trimesh resolver reading names relative to the OBJ's folder in the archive and
    recording the ones it cannot find (trimesh itself only logs them)."""

    def __init__(self, archive: zipfile.ZipFile, folder: str):
        self.archive = archive
        self.folder = folder
        self.missing: list[str] = []
        self.undecodable: list[str] = []
        self._lower = {n.lower(): n for n in archive.namelist()}

    def _member(self, name: str) -> str:
        clean = name.strip().strip('"').replace("\\", "/")
        return posixpath.normpath(posixpath.join(self.folder, clean)).lstrip("/")

    def get(self, name: str) -> bytes:
        member = self._member(name)
        found = member if member in self._lower.values() else self._lower.get(member.lower())
        if found is None:  # exported on case-insensitive file systems: match case-blind
            self.missing.append(member)
            raise FileNotFoundError(member)
        data = self.archive.read(found)
        if posixpath.splitext(found)[1].lower() in _IMAGE_SUFFIXES:
            try:  # trimesh drops an image PIL cannot open without a word: note it here
                Image.open(io.BytesIO(data))
            except (OSError, ValueError, SyntaxError):
                self.undecodable.append(found)
        return data

    def __getitem__(self, name: str) -> bytes:
        return self.get(name)

    def __contains__(self, name: str) -> bool:
        return self._member(name).lower() in self._lower

    def keys(self) -> list[str]:
        prefix = self.folder.rstrip("/") + "/"
        return [n[len(prefix):] for n in self.archive.namelist() if n.startswith(prefix)]

    def namespaced(self, namespace: str) -> _ArchiveResolver:
        return _ArchiveResolver(self.archive, posixpath.join(self.folder, namespace))


def _linear_map(model: CatalogModel, lo: np.ndarray, hi: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """3x3 from OBJ coordinates to project axes: catalog rotation, per-axis scale to the
    catalog size, then the change of frame."""
    extent = hi - lo
    target = np.array([model.width, model.height, model.depth])
    scale = np.where(extent > _MIN_EXTENT, target / np.maximum(extent, _MIN_EXTENT), 1.0)
    return SH3D_TO_PROJECT @ np.diag(scale) @ rotation


def _image_array(image, where: str) -> np.ndarray:
    try:
        image.load()
        mode = "RGBA" if image.mode in ("RGBA", "LA", "PA") or "transparency" in image.info else "RGB"
        return np.ascontiguousarray(np.asarray(image.convert(mode), dtype=np.uint8))
    except (OSError, ValueError, SyntaxError) as e:  # PIL raises these for truncated / bad images
        raise AssetError(where, f"texture cannot be decoded ({e})") from e


def _parts_of(scene, path: str) -> list:
    import trimesh

    meshes = [g for g in scene.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if not meshes:
        raise AssetError(path, "the OBJ holds no triangles")
    return meshes


def _mtl_member(resolver: _ArchiveResolver, obj: bytes) -> str | None:
    """The archive member of the OBJ's (first, as trimesh reads only that) ``mtllib``."""
    for line in obj.decode("utf-8", "replace").splitlines():
        if line.startswith("mtllib"):
            return resolver._member(line[6:])
    return None


def load_model(archive_path: Path, model: CatalogModel, missing_textures: MissingTextures = "error") -> AssetMesh:
    """Load ``model`` from its archive, sized and in the project frame (module docstring).

    Raises :class:`AssetError` naming ``archive!/file`` for a missing or broken OBJ,
    MTL or image, and for a missing texture unless ``missing_textures="diffuse"``.
    """
    import trimesh

    where = f"{archive_path}!/{model.member}"
    try:
        archive = zipfile.ZipFile(archive_path)
    except (zipfile.BadZipFile, EOFError, OSError) as e:
        raise AssetError(str(archive_path), f"not a readable zip archive ({e})") from e
    with archive:
        resolver = _ArchiveResolver(archive, posixpath.dirname(model.member))
        try:
            data = archive.read(model.member)
        except KeyError as e:
            raise AssetError(where, "the model file is not in the archive") from e
        except (zipfile.BadZipFile, EOFError, OSError) as e:  # truncated member / bad CRC
            raise AssetError(where, f"the model file cannot be read ({e})") from e
        # trimesh logs every asset it cannot resolve; the resolver records them and this
        # function reports them (raises or lists them), so its log would only repeat it
        logging.getLogger("trimesh").setLevel(logging.ERROR)
        try:
            with warnings.catch_warnings():  # trimesh's colour summary of NaN texels warns, harmlessly
                warnings.simplefilter("ignore", RuntimeWarning)
                scene = trimesh.load_scene(io.BytesIO(data), file_type="obj", resolver=resolver,
                                           process=False)  # fmt: skip
                meshes = _parts_of(scene, where)
        except (ValueError, IndexError, KeyError, TypeError, UnicodeDecodeError) as e:
            raise AssetError(where, f"the OBJ cannot be parsed ({type(e).__name__}: {e})") from e
        mtl = _mtl_member(resolver, data)
        if mtl is not None and mtl in resolver.missing:  # no materials at all: never drawn so
            raise AssetError(f"{archive_path}!/{mtl}", f"material library of {model.member} is not in the archive")
        if resolver.undecodable:
            raise AssetError(f"{archive_path}!/{resolver.undecodable[0]}",
                             f"texture referenced by {model.member} cannot be decoded")  # fmt: skip
        lacking = tuple(dict.fromkeys(resolver.missing))
        if lacking and missing_textures == "error":
            raise AssetError(f"{archive_path}!/{lacking[0]}",
                             f"texture referenced by {model.member} is not in the archive")  # fmt: skip
        textures = {}
        for m in meshes:
            image = getattr(getattr(m.visual, "material", None), "image", None)
            if image is not None and id(image) not in textures:
                name = image.info.get("file_path", "?")
                textures[id(image)] = (_image_array(image, f"{archive_path}!/{resolver._member(name)}"), name)
    rotation = np.array(model.model_rotation, float).reshape(3, 3) if model.model_rotation else np.eye(3)
    rotated = [np.asarray(m.vertices, float) @ rotation.T for m in meshes]
    allpos = np.concatenate(rotated)
    if not np.isfinite(allpos).all():
        raise AssetError(where, "the OBJ has non-finite vertices")
    lo, hi = allpos.min(axis=0), allpos.max(axis=0)
    linear = _linear_map(model, lo, hi, rotation)
    # centre of the footprint and the base, in rotated OBJ coordinates
    anchor = np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])
    anchor_project = _linear_map(model, lo, hi, np.eye(3)) @ anchor
    flip = np.linalg.det(linear) < 0
    normal_map = np.linalg.inv(linear).T
    parts = []
    for m in meshes:
        pos = np.asarray(m.vertices, float) @ linear.T - anchor_project
        nrm = np.asarray(m.vertex_normals, float) @ normal_map.T
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        faces = np.asarray(m.faces, np.uint32)
        if flip:
            faces = faces[:, ::-1]
        material = getattr(m.visual, "material", None)
        uv = getattr(m.visual, "uv", None)
        image = getattr(material, "image", None)
        texture, name = textures.get(id(image), (None, None)) if image is not None else (None, None)
        diffuse = getattr(material, "diffuse", None)
        rgba = np.asarray(diffuse if diffuse is not None else m.visual.main_color, dtype=np.uint8)
        has_uv = texture is not None and uv is not None and len(uv) == len(pos)
        parts.append(MeshPart(
            pos.astype(np.float32), nrm.astype(np.float32),
            np.asarray(uv, np.float32) if has_uv else None, faces,
            (int(rgba[0]), int(rgba[1]), int(rgba[2])), float(rgba[3]) / 255.0,
            texture if has_uv else None, name if has_uv else None,
        ))  # fmt: skip
    return AssetMesh(model, tuple(parts), lacking)
