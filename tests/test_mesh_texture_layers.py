"""One texture layer per image object when meshes are concatenated: a catalog model placed
several times in a house uploads its images once, and every face still samples the image
it sampled before."""

from __future__ import annotations

import numpy as np
import pytest

from compassnav.sim.assets import catalogs_installed
from compassnav.sim.config import HouseConfig
from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural.house import generate_house


def _quad(layer: int, textures: tuple[np.ndarray, ...]) -> SceneMesh:
    n = 4
    return SceneMesh(np.zeros((n, 3), np.float32), np.tile(np.float32([0, 0, 1]), (n, 1)), np.zeros((n, 3), np.uint8),
                     np.zeros(n, np.int32), np.full(n, Material.TEXTURED, np.uint8), np.array([[0, 1, 2], [0, 2, 3]], np.uint32),
                     np.zeros((n, 2), np.float32), np.full(n, layer, np.int32), textures)  # fmt: skip


def test_a_shared_image_keeps_one_layer_and_faces_keep_their_image():
    red, blue = np.full((2, 2, 3), (255, 0, 0), np.uint8), np.full((2, 2, 3), (0, 0, 255), np.uint8)
    twin_red = red.copy()  # equal bytes, another object: kept apart (identity, not content)
    meshes = [_quad(0, (red,)), _quad(1, (blue, red)), _quad(0, (twin_red,)), _quad(-1, ())]
    merged = SceneMesh.concatenate(meshes)
    assert len(merged.textures) == 3 and merged.textures[0] is red and merged.textures[1] is blue
    sampled = [merged.textures[k] if k >= 0 else None for k in merged.layer[::4]]
    expected = [red, red, twin_red, None]
    assert all(a is b for a, b in zip(sampled, expected, strict=True))


def test_a_catalog_house_uploads_each_image_once():
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed")
    house = generate_house(2, HouseConfig(furniture="catalog"))
    ids = [id(t) for t in house.mesh.textures]
    assert len(ids) == len(set(ids)) and len(ids) > 0
    placed = [p.model for p in house.placed if p.model]
    assert len(placed) > len(set(placed)), "the house places some model twice (what this test is about)"
    used = np.unique(house.mesh.layer[house.mesh.layer >= 0])
    assert np.array_equal(used, np.arange(len(ids))), "every layer is sampled by some face, none dangles"


def test_texture_planes_never_outlive_their_texture():
    import gc  # noqa: PLC0415
    import weakref  # noqa: PLC0415

    from compassnav.sim.assets import flatten  # noqa: PLC0415

    rgb = np.zeros((4, 4, 3), np.uint8)
    assert flatten._rgb(rgb) is rgb, "an RGB texture is its own planes"
    gone = weakref.ref(rgb)
    del rgb
    gc.collect()
    assert gone() is None, "nothing keeps an RGB texture alive"
    rgba = np.zeros((4, 4, 4), np.uint8)
    planes = flatten._rgb(rgba)
    assert planes.shape == (4, 4, 3) and flatten._rgb(rgba) is planes, "an RGBA texture's copy is made once"
    before = len(flatten._RGB)
    del rgba
    gc.collect()
    assert len(flatten._RGB) == before - 1, "and dropped with it"
