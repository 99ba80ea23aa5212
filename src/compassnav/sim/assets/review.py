"""Contact sheets of catalog models, for reviewing the catalog map by eye.

Why: a model's name does not say what it looks like ("toilet paper dispenser" is not a
toilet); the map in ``catalog_map.yaml`` is reviewed by looking at each mapped model as
the agent's renderer draws it. Each tile shows one model from a three-quarter front view
(its front faces +x), framed to its size, with its catalog id underneath.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from compassnav.sim.assets.catalog import Catalog, CatalogModel
from compassnav.sim.assets.errors import AssetError
from compassnav.sim.assets.flatten import to_scene_mesh
from compassnav.sim.assets.loader import AssetMesh, load_model
from compassnav.sim.mesh import SceneMesh
from compassnav.sim.types import Camera, CameraIntrinsics, Pose


@dataclass(frozen=True)
class SheetLayout:
    """Tile size, view and grid of a contact sheet."""

    tile_px: int = 160
    label_px: int = 14
    columns: int = 8
    hfov_deg: float = 45.0
    azimuth_deg: float = 35.0  # from the model's front (+x) towards its right (+y)
    elevation_deg: float = 22.0  # camera above the model's mid-height
    margin: float = 1.25  # framing: distance = margin * bounding radius / tan(hfov / 2)
    floor_rgb: tuple[int, int, int] = (170, 170, 165)  # a floor square, so dark models show
    backend: str = "ray"  # "gl" samples the textures; "ray" draws texture-average colours


def _floor(half: float, rgb: tuple[int, int, int]) -> SceneMesh:
    """A square floor (instance 0) under the model, ``half`` metres from its centre."""
    pos = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], np.float32)
    return SceneMesh(pos, np.tile(np.array([0, 0, 1], np.float32), (4, 1)),
                     np.tile(np.array(rgb, np.uint8), (4, 1)), np.zeros(4, np.int32),
                     np.zeros(4, np.uint8), np.array([[0, 1, 2], [0, 2, 3]], np.uint32))  # fmt: skip


def _tile(mesh: SceneMesh, top: float, radius: float, layout: SheetLayout) -> np.ndarray:
    from compassnav.sim.procedural.renderer import make_renderer

    hfov = math.radians(layout.hfov_deg)
    distance = layout.margin * radius / math.tan(hfov / 2)
    az, el = math.radians(layout.azimuth_deg), math.radians(layout.elevation_deg)
    ground = distance * math.cos(el)
    eye_height = top / 2 + distance * math.sin(el)
    camera = Camera(CameraIntrinsics(layout.tile_px, layout.tile_px, hfov), eye_height, -el)
    pose = Pose(ground * math.cos(az), ground * math.sin(az), az + math.pi)
    renderer = make_renderer(mesh, camera, layout.backend)
    try:
        rgb, _, _ = renderer.render(pose)
    finally:
        renderer.close()
    return rgb


def model_tile(asset: AssetMesh, layout: SheetLayout) -> np.ndarray:
    """One tile: ``asset`` on a floor square, framed to its size from the layout's view."""
    lo, hi = asset.bounds
    radius = float(np.linalg.norm(hi - lo)) / 2
    mesh = SceneMesh.concatenate([to_scene_mesh(asset, 1, 0.0, 0.0, 0.0), _floor(4 * radius, layout.floor_rgb)])
    return _tile(mesh, float(hi[2]), radius, layout)


def contact_sheet(catalog: Catalog, models: list[CatalogModel], path: Path,
                  layout: SheetLayout | None = None) -> list[AssetError]:  # fmt: skip
    """Render ``models`` into one PNG at ``path``; models that fail to load get a blank
    tile and their errors are returned (a review sheet must show every entry). Labels
    are the position in ``models`` and the id; ``*`` marks a model drawn with a missing
    texture in its diffuse colour."""
    layout = layout or SheetLayout()
    rows = max(1, math.ceil(len(models) / layout.columns))
    tile_h = layout.tile_px + layout.label_px
    sheet = Image.new("RGB", (layout.columns * layout.tile_px, rows * tile_h), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    errors: list[AssetError] = []
    for k, model in enumerate(models):
        x0, y0 = (k % layout.columns) * layout.tile_px, (k // layout.columns) * tile_h
        label = f"{k} " + model.id.split("#", 1)[-1][:22]
        try:
            asset = load_model(catalog.info(model).path, model, missing_textures="diffuse")
        except AssetError as e:
            errors.append(e)
            draw.text((x0 + 2, y0 + 2), "LOAD ERROR", fill=(200, 0, 0))
        else:
            label += "*" if asset.missing_textures else ""
            sheet.paste(Image.fromarray(model_tile(asset, layout)), (x0, y0))
        draw.text((x0 + 2, y0 + layout.tile_px), label, fill=(0, 0, 0))
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return errors
