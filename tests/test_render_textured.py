"""Textured meshes (catalog models, issue 19): the mesh format, gl texture sampling with
mipmaps, no culling of textured faces, and the gl/ray cross-check on depth and ids."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from tests.sh3f_fixtures import make_install

from compassnav.sim.assets import AssetConfig, load_model, read_catalogs, to_scene_mesh
from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural.render_gl import (
    GLRenderer,
    GLUnavailableError,
    cull_groups,
    texture_layers,
)
from compassnav.sim.procedural.render_ray import RayRenderer
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

INTR = CameraIntrinsics(96, 96, math.radians(60.0))
CAMERA = Camera(INTR, 1.0)
POSE = Pose(0.0, 0.0, 0.0)  # at the origin looking +x, the eye 1 m up
QUAD_ID = 5
RED, BLUE = (255, 0, 0), (0, 0, 255)


def _checker(cells: int, side: int, a=RED, b=BLUE) -> np.ndarray:
    """``cells`` x ``cells`` checkerboard, ``a`` in the top-left cell."""
    ij = (np.arange(side) * cells // side)
    mask = (ij[:, None] + ij[None, :]) % 2 == 0
    return np.where(mask[..., None], np.array(a, np.uint8), np.array(b, np.uint8)).astype(np.uint8)


def quad(x: float, half: float, material: int, texture: np.ndarray | None, facing_camera: bool = True) -> SceneMesh:
    """A square at distance ``x`` ahead, centred on the eye, u to the image's right and v
    up; wound counter-clockwise seen from the camera unless ``facing_camera`` is False."""
    pos = np.array([[x, half, 1 - half], [x, -half, 1 - half], [x, -half, 1 + half], [x, half, 1 + half]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    if not facing_camera:
        faces = faces[:, ::-1].copy()
    return SceneMesh(
        pos, np.tile(np.array([-1, 0, 0], np.float32), (4, 1)), np.full((4, 3), 128, np.uint8),
        np.full(4, QUAD_ID, np.int32), np.full(4, material, np.uint8), faces,
        uv if texture is not None else None, np.zeros(4, np.int32) if texture is not None else None,
        (texture,) if texture is not None else (),
    )  # fmt: skip


def _gl(mesh: SceneMesh, **kw) -> GLRenderer:
    try:
        return GLRenderer(mesh, CAMERA, **kw)
    except GLUnavailableError as e:  # pragma: no cover - CI installs Mesa EGL
        pytest.skip(f"no EGL context: {e}")


def test_untextured_mesh_keeps_its_digest_and_concatenation():
    plain = quad(2.0, 0.5, Material.PLAIN, None)
    old = hashlib.sha256()
    for a in (plain.positions, plain.normals, plain.colors, plain.instance, plain.material, plain.faces):
        old.update(np.ascontiguousarray(a).tobytes())
    assert plain.digest() == old.hexdigest()
    both = SceneMesh.concatenate([plain, plain])
    assert both.uv is None and both.layer is None and both.textures == ()


def test_concatenation_offsets_texture_layers():
    t1, t2 = _checker(2, 8), _checker(4, 8)
    a, b = quad(2.0, 0.5, Material.TEXTURED, t1), quad(3.0, 0.5, Material.TEXTURED, t2)
    plain = quad(4.0, 0.5, Material.PLAIN, None)
    mesh = SceneMesh.concatenate([a, plain, b])
    assert len(mesh.textures) == 2 and mesh.textures[1] is t2
    np.testing.assert_array_equal(mesh.layer, [0] * 4 + [-1] * 4 + [1] * 4)
    np.testing.assert_array_equal(mesh.uv[4:8], 0.0)
    assert mesh.digest() != SceneMesh.concatenate([a, plain, a]).digest()


def test_texture_layers_are_resampled_and_flipped_for_gl():
    layers = texture_layers((_checker(2, 8), _checker(2, 512)), side=16)
    assert layers.shape == (2, 16, 16, 3)
    # memory row 0 is v = 0, the image's bottom row: the bottom-left cell is blue
    assert tuple(layers[0, 2, 2]) == BLUE and tuple(layers[0, 13, 2]) == RED


def _renderer(backend: str, mesh: SceneMesh):
    return _gl(mesh) if backend == "gl" else RayRenderer(mesh, CAMERA)


@pytest.mark.parametrize("backend", ["gl", "ray"])
def test_the_texture_is_sampled_where_vertex_colours_are_grey(backend):
    mesh = quad(2.0, 0.5, Material.TEXTURED, _checker(2, 64))
    with _renderer(backend, mesh) as r:
        rgb, depth, ids = r.render(POSE)
    rows, cols = np.nonzero(ids == QUAD_ID)
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    qr, qc = (r1 - r0) // 4, (c1 - c0) // 4
    top_left, top_right = rgb[r0 + qr, c0 + qc].astype(int), rgb[r0 + qr, c1 - qc].astype(int)
    bottom_left = rgb[r1 - qr, c0 + qc].astype(int)
    assert top_left[0] > 2 * top_left[2] + 20, top_left  # red cell (the image's top-left)
    assert top_right[2] > 2 * top_right[0] + 20, top_right  # blue: u grows to the right
    assert bottom_left[2] > 2 * bottom_left[0] + 20, bottom_left  # blue: v grows upwards
    np.testing.assert_allclose(depth[ids == QUAD_ID], 2.0, atol=1e-4)


@pytest.mark.parametrize("backend", ["gl", "ray"])
def test_mipmaps_average_a_fine_texture_seen_from_afar(backend):
    fine = _checker(256, 256, (255, 255, 255), (0, 0, 0))  # one-texel cells
    with _renderer(backend, quad(8.0, 0.5, Material.TEXTURED, fine)) as r:
        rgb, _, ids = r.render(POSE)
    seen = rgb[ids == QUAD_ID].astype(float)
    assert len(seen) > 30
    assert seen.std(axis=0).max() < 12.0  # mipmapped: an even grey, not aliased texels
    assert 40.0 < seen.mean() < 200.0


def test_textured_faces_are_never_culled():
    back = quad(2.0, 0.5, Material.TEXTURED, _checker(2, 8), facing_camera=False)
    plain_back = quad(2.0, 0.5, Material.PLAIN, None, facing_camera=False)
    with _gl(back, cull_back_faces=True) as gl:
        ids = gl.render(POSE)[2]
        assert (ids == QUAD_ID).sum() > 100
        np.testing.assert_array_equal(gl.render_instance(POSE), ids)
        gl.set_mesh(plain_back)
        assert not (gl.render(POSE)[2] == QUAD_ID).any()  # the plain back face is culled
    assert cull_groups(-2, [(Material.PLAIN, 0, 6), (Material.TEXTURED, 6, 3), (Material.TEXTURED, 9, 3)]) == [
        (-2, 0, 6, False), (-2, 6, 6, True)]  # fmt: skip


def test_a_catalog_model_in_gl_and_ray_agrees_on_depth_and_ids(tmp_path):
    folder, cr = make_install(tmp_path)
    catalog = read_catalogs(AssetConfig(catalog_dir=folder, copyright_file=cr))
    model = next(m for m in catalog.models if m.catalog == "Alpha")
    asset = load_model(catalog.info(model).path, model)
    mesh = to_scene_mesh(asset, 9, 1.6, 0.1, math.pi + 0.3)  # front turned towards the camera
    assert mesh.textured and set(np.unique(mesh.material).tolist()) == {Material.TEXTURED}
    with _gl(mesh, cull_back_faces=True) as gl, RayRenderer(mesh, CAMERA) as ray:
        g, r = gl.render(POSE), ray.render(POSE)
    hit = g[2] == 9
    assert hit.sum() > 200
    assert (g[2] == r[2]).mean() >= 0.995
    assert np.median(np.abs(g[1][hit] - r[1][hit])) < 1e-3
    # the front face's texture (red left half) shows, in both
    assert (g[0][hit][:, 0] > 2 * g[0][hit][:, 2] + 20).any()
    both = hit & (r[2] == 9)
    assert np.abs(g[0][both].astype(int) - r[0][both]).mean() < 6.0


def test_gl_and_ray_textures_agree():
    mesh = SceneMesh.concatenate([quad(2.0, 0.5, Material.TEXTURED, _checker(4, 64)),
                                  quad(3.0, 1.5, Material.TEXTURED, _checker(8, 128, (20, 200, 20)))])  # fmt: skip
    with _gl(mesh) as gl, RayRenderer(mesh, CAMERA) as ray:
        g, r = gl.render(POSE), ray.render(POSE)
    assert (g[2] == r[2]).mean() >= 0.995
    diff = np.abs(g[0].astype(int) - r[0])
    assert diff.mean() < 4.0 and np.median(diff) <= 1.0
