"""Loaded (and simplified) catalog models kept on disk between processes.

Why: parsing a model's OBJ takes 0.1-2 s in trimesh's Python reader and simplifying it
as long again, and every process that builds houses (each data worker, each test run, each
``eval run``) would pay it for the same models. A model is stored once as a ``.npz`` of its
arrays (no pickle), named by a digest of everything its arrays depend on: the archive's
bytes, the catalog entry (size, rotation), the level of detail and :data:`CACHE_FORMAT`.
Nothing stale can be read back: a changed archive or entry is another name.

The folder is ``$COMPASSNAV_CACHE_DIR/models``, else ``$XDG_CACHE_HOME/compassnav/models``,
else ``~/.cache/compassnav/models``. Files are written to a temporary name and renamed,
so concurrent writers of one model (two workers) leave one whole file; a file that cannot
be read back (truncated, corrupted) is reported, rebuilt and replaced. A cache that cannot
be written (read-only, disk full) costs time, not the run: the model is used from memory
and a warning says so once.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import zipfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

from compassnav.sim.assets.catalog import CatalogModel
from compassnav.sim.assets.loader import AssetMesh, MeshPart

CACHE_FORMAT = 1
"""Bump when :func:`~compassnav.sim.assets.loader.load_model` or the level of detail would
give other arrays for the same inputs: old files then go unread."""
CACHE_ENV = "COMPASSNAV_CACHE_DIR"

log = logging.getLogger(__name__)


def default_cache_dir() -> Path:
    """Where models are cached (module docstring)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]) / "models"
    base = Path(os.environ["XDG_CACHE_HOME"]) if os.environ.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return base / "compassnav" / "models"


def cache_key(archive_digest: str, model: CatalogModel, lod: str | None) -> str:
    """The file name (without suffix) of a model's arrays."""
    what = {"format": CACHE_FORMAT, "archive": archive_digest, "model": asdict(model), "lod": lod}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


class ModelCache:
    """``get`` / ``put`` of :class:`AssetMesh` arrays in ``folder`` (module docstring)."""

    def __init__(self, folder: Path | None = None) -> None:
        self.folder = folder or default_cache_dir()
        self.hits = self.misses = self.unreadable = 0
        self.write_error: str | None = None

    def get(self, key: str, model: CatalogModel) -> AssetMesh | None:
        path = self.folder / f"{key}.npz"
        if not path.is_file():
            self.misses += 1
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                mesh = _from_arrays(dict(data), model)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
            self.unreadable += 1
            log.warning("model cache: %s cannot be read (%s: %s); rebuilding it", path, type(e).__name__, e)
            return None
        self.hits += 1
        return mesh

    def put(self, key: str, mesh: AssetMesh) -> None:
        if self.write_error is not None:
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=f".{key}.", suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as f:
                    np.savez(f, **_to_arrays(mesh))
                os.replace(tmp, self.folder / f"{key}.npz")
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError as e:  # read-only, disk full: the model is still used from memory
            self.write_error = f"{type(e).__name__}: {e}"
            log.warning("model cache: cannot write to %s (%s); models are rebuilt in each process",
                        self.folder, self.write_error)  # fmt: skip


def _to_arrays(mesh: AssetMesh) -> dict[str, np.ndarray]:
    textures: dict[int, int] = {}
    out: dict[str, np.ndarray] = {}
    parts = []
    for k, p in enumerate(mesh.parts):
        tex = -1
        if p.texture is not None:
            tex = textures.setdefault(id(p.texture), len(textures))
            out[f"texture{tex}"] = p.texture
        parts.append({"color": list(p.color), "opacity": p.opacity, "texture": tex, "texture_name": p.texture_name})
        out[f"positions{k}"], out[f"normals{k}"], out[f"faces{k}"] = p.positions, p.normals, p.faces
        if p.uv is not None:
            out[f"uv{k}"] = p.uv
    meta = {"parts": parts, "missing_textures": list(mesh.missing_textures)}
    out["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return out


def _from_arrays(data: dict[str, np.ndarray], model: CatalogModel) -> AssetMesh:
    meta = json.loads(data["meta"].tobytes().decode())
    parts = []
    for k, p in enumerate(meta["parts"]):
        texture = data[f"texture{p['texture']}"] if p["texture"] >= 0 else None
        parts.append(MeshPart(data[f"positions{k}"], data[f"normals{k}"], data.get(f"uv{k}"), data[f"faces{k}"],
                              tuple(p["color"]), float(p["opacity"]), texture, p["texture_name"]))  # fmt: skip
    if not parts:
        raise ValueError("no parts")
    return AssetMesh(model, tuple(parts), tuple(meta["missing_textures"]))
