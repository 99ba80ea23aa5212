"""What produced a dataset, recorded so a rerun can check it would produce the same bytes.

The writer promises byte-identical shards for the same seed and config, but only on the
same software: the pixels depend on the renderer that actually drew them (``gl`` or
``ray``, and the GL driver or embree build under it), the PNG and parquet bytes on
Pillow and pyarrow, the geodesic labels on scikit-fmm, the overlaid digits on the font
file, the furniture on the asset source (``asset_source``: the procedural primitives or
the catalogs' digests, as ``sim.house.furniture`` resolves on this machine).
:func:`environment` gathers these into the manifest block that resume compares;
:func:`house_digest` names a house's geometry so a test can pin it.
"""

from __future__ import annotations

import hashlib
import json
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from compassnav.sim.config import SimConfig
    from compassnav.sim.mesh import SceneMesh
    from compassnav.sim.navgrid import NavigableGrid

PACKAGES = ("numpy", "Pillow", "opencv-python-headless", "pyarrow", "scikit-fmm", "moderngl", "embreex", "numba")
"""Distributions whose versions can change a sample's bytes (images, labels, files)."""

FONT_PROBE_SIZE_PX = 16  # any size: the overlay opens the same file at every size
PILLOW_DEFAULT_FONT = "pillow-default"  # the overlay's fallback when no DejaVu file exists
_CHUNK = 1 << 20


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution, ``None`` where it is not installed (a
    missing optional backend is a fact about the environment, not an error)."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


def overlay_font() -> dict[str, str | None]:
    """The font file the action overlay draws its digits with: ``{"file": basename,
    "sha256": ...}``. Asks the overlay itself which font it opens (it searches several
    DejaVu paths, then falls back to Pillow's built-in font), so the record names what
    is used, not what is expected."""
    from PIL import ImageFont  # noqa: PLC0415

    from compassnav.decision.overlay import _font  # noqa: PLC0415  (the overlay's own choice)

    font = _font(FONT_PROBE_SIZE_PX)
    path = font.path if isinstance(font, ImageFont.FreeTypeFont) else None
    if isinstance(path, str | Path) and Path(path).is_file():
        return {"file": Path(path).name, "sha256": _sha256_file(Path(path))}
    return {"file": PILLOW_DEFAULT_FONT, "sha256": None}  # pinned by Pillow's version


def asset_source(sim: SimConfig) -> dict[str, Any] | None:
    """What the houses of ``sim`` are furnished from (``sim.assets.source``), or None
    for a backend other than the procedural houses (it brings its own scenes)."""
    if sim.backend != "procedural":
        return None
    from compassnav.sim.assets.source import asset_source_record  # noqa: PLC0415  (reads the catalogs)

    return asset_source_record(sim.house.furniture, sim.house.model_triangles)


def environment(render: dict[str, Any], assets: dict[str, Any] | None = None) -> dict[str, Any]:
    """The manifest's ``environment`` block: ``render`` (the renderer actually used,
    ``{"name": "gl" | "ray", "driver": ...}``, as ``render_info`` reports it), the
    versions of :data:`PACKAGES`, the overlay font and, where given, ``asset_source``
    (:func:`asset_source`).

    Strict JSON, compared whole on resume: a dataset must not mix shards drawn by
    different renderers, written by different libraries or showing other furniture.
    """
    env = {
        "render": {str(k): (None if v is None else str(v)) for k, v in render.items()},
        "packages": package_versions(),
        "overlay_font": overlay_font(),
    }
    if assets is not None:
        env["asset_source"] = json.loads(json.dumps(assets))
    return env


def house_digest(grid: NavigableGrid, mesh: SceneMesh) -> str:
    """sha256 over a house's navigable grid (free cells, origin, cell size) and its mesh
    (``SceneMesh.digest``): equal digests mean the same floor plan and the same geometry,
    so the same labels and pictures for the same episodes. Takes the backend-neutral
    parts (``house.navgrid, house.mesh``), as data/ does not import a backend."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(grid.free, dtype=np.bool_).tobytes())
    h.update(np.asarray(grid.free.shape, dtype=np.int64).tobytes())
    h.update(np.asarray([*grid.origin, grid.cell_size], dtype=np.float64).tobytes())
    h.update(mesh.digest().encode())
    return h.hexdigest()
