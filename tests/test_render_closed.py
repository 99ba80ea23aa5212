"""Back-face culling of the catalog models' closed pieces: which faces count as closed
(sim/assets/closed.py), how the flag rides on the mesh, and that the gl renderer culls a
closed textured piece's back faces, never an open one's, with the same pixels."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tests.sh3f_fixtures import make_install
from tests.test_render_textured import CAMERA, POSE, QUAD_ID, _checker, _gl, quad

from compassnav.sim.assets import AssetConfig, load_model, read_catalogs, to_scene_mesh
from compassnav.sim.assets.closed import closed_faces
from compassnav.sim.assets.flatten import model_closed_faces
from compassnav.sim.assets.loader import MeshPart
from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural import render_gl
from compassnav.sim.procedural.render_ray import RayRenderer

# each side of a cube: (outward normal, u); v = normal x u, so corners in (u, v) order
# (-1,-1), (1,-1), (1,1), (-1,1) run counter-clockwise seen from outside
_SIDES = [((0, 0, -1), (1, 0, 0)), ((0, 0, 1), (1, 0, 0)), ((-1, 0, 0), (0, 1, 0)),
          ((1, 0, 0), (0, 1, 0)), ((0, -1, 0), (0, 0, 1)), ((0, 1, 0), (0, 0, 1))]


def cube(centre=(0.0, 0.0, 0.0), half: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (24, 3), normals (24, 3), faces (12, 3)) of an outward-wound cube, each
    side with its own 4 vertices (as a textured model's seams split them)."""
    pos, nrm, faces = [], [], []
    for n, u in _SIDES:
        n, u = np.array(n, float), np.array(u, float)
        v = np.cross(n, u)
        k = len(pos)
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            pos.append(np.array(centre) + half * (n + a * u + b * v))
            nrm.append(n)
        faces += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return np.array(pos, np.float32), np.array(nrm, np.float32), np.array(faces, np.uint32)


def test_a_closed_outward_cube_is_closed_and_its_variants_are_not():
    pos, _, faces = cube()
    assert closed_faces(pos, faces).all()  # split seams merge by position
    assert not closed_faces(pos, faces[:-1]).any()  # a missing triangle opens it
    assert not closed_faces(pos, faces[:, ::-1]).any()  # inside-out: negative volume
    flipped = faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert not closed_faces(pos, flipped).any()  # inconsistent winding
    sheet = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    card = np.concatenate([sheet, sheet[:, ::-1]])  # a two-sided card: closed, but flat
    assert not closed_faces(pos, card).any()
    assert closed_faces(pos, np.zeros((0, 3), np.uint32)).shape == (0,)


def test_closed_pieces_are_found_apart_from_open_ones_in_one_mesh():
    pos_a, _, faces_a = cube()
    pos_b, _, faces_b = cube(centre=(3.0, 0.0, 0.0))
    pos = np.concatenate([pos_a, pos_b])
    faces = np.concatenate([faces_a, faces_b[:-2] + len(pos_a)])  # the second cube lacks a side
    flags = closed_faces(pos, faces)
    assert flags[: len(faces_a)].all() and not flags[len(faces_a):].any()


def test_groups_keep_vertices_apart():
    pos, _, faces = cube()
    sides = np.repeat([0, 1], 12)  # the first three sides one part, the last three another
    assert closed_faces(pos, faces).all()
    assert not closed_faces(pos, faces, groups=sides).any()  # no part is closed on its own
    twice = closed_faces(np.concatenate([pos, pos]), np.concatenate([faces, faces + 24]), np.repeat([0, 1], 24))
    assert twice.all()  # two coincident cubes, each closed within its own part


def _model(tmp_path):
    folder, cr = make_install(tmp_path)
    catalog = read_catalogs(AssetConfig(catalog_dir=folder, copyright_file=cr))
    model = next(m for m in catalog.models if m.catalog == "Alpha")
    return load_model(catalog.info(model).path, model)


def test_to_scene_mesh_marks_the_closed_parts_faces(tmp_path):
    asset = _model(tmp_path)
    pos, nrm, faces = cube(centre=(0.0, 0.0, 0.5))
    closed = MeshPart(pos, nrm, None, faces, (200, 50, 50), 1.0, None, None)
    open_ = dataclasses.replace(closed, positions=pos + np.float32([0.0, 2.0, 0.0]), faces=faces[:-2].copy())
    asset = dataclasses.replace(asset, parts=(closed, open_))
    mesh = to_scene_mesh(asset, 3, 1.0, 2.0, 0.4)
    assert mesh.closed.tolist() == [True] * 12 + [False] * 10
    assert model_closed_faces(asset) is model_closed_faces(asset)  # once per loaded model
    both = SceneMesh.concatenate([quad(2.0, 0.5, Material.PLAIN, None), mesh])
    assert both.closed.tolist() == [False, False] + mesh.closed.tolist()
    assert both.digest() != dataclasses.replace(both, closed=None).digest()


def _textured_cube(closed: bool | None) -> SceneMesh:
    pos, nrm, faces = cube(centre=(2.5, 0.0, 1.0), half=0.4)
    uv = np.tile(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32), (6, 1))
    flags = None if closed is None else np.full(len(faces), closed)
    return SceneMesh(pos, nrm, np.full((24, 3), 128, np.uint8), np.full(24, QUAD_ID, np.int32),
                     np.full(24, Material.TEXTURED, np.uint8), faces, uv, np.zeros(24, np.int32),
                     (_checker(4, 64),), flags)  # fmt: skip


def test_a_closed_textured_back_face_is_culled_and_an_open_one_is_not():
    back = quad(2.0, 0.5, Material.TEXTURED, _checker(2, 8), facing_camera=False)
    with _gl(dataclasses.replace(back, closed=np.ones(2, bool)), cull_back_faces=True) as gl:
        assert not (gl.render(POSE)[2] == QUAD_ID).any()  # marked closed: culled like a primitive
        assert not (gl.render_instance(POSE) == QUAD_ID).any()
        gl.set_mesh(dataclasses.replace(back, closed=np.zeros(2, bool)))
        assert (gl.render(POSE)[2] == QUAD_ID).sum() > 100  # open: drawn from behind
        assert (gl.render_instance(POSE) == QUAD_ID).sum() > 100
    with _gl(dataclasses.replace(back, closed=np.ones(2, bool)), cull_back_faces=False) as gl:
        assert (gl.render(POSE)[2] == QUAD_ID).sum() > 100  # a renderer that culls nothing


@pytest.mark.parametrize("per_material", [True, False])
def test_culling_a_closed_piece_changes_no_pixel(per_material):
    with _gl(_textured_cube(None), cull_back_faces=True, per_material=per_material) as gl:
        ref = gl.render(POSE)
        gl.set_mesh(_textured_cube(True))
        got = gl.render(POSE)
    assert (ref[2] == QUAD_ID).sum() > 300
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(a, b)
    with RayRenderer(_textured_cube(True), CAMERA) as ray:  # the ray renderer culls nothing
        r = ray.render(POSE)
    assert (r[2] == got[2]).mean() >= 0.995


def test_unculled_faces_draw_after_the_culled_ones_in_one_run():
    n = 12
    mesh = _textured_cube(True)
    wall = dataclasses.replace(quad(4.0, 2.0, Material.PLASTER, None), instance=np.zeros(4, np.int32))
    mesh = SceneMesh.concatenate([dataclasses.replace(mesh, closed=np.arange(n) % 2 == 0), wall])
    order = render_gl.occluders_order(mesh)
    unculled = render_gl.unculled_faces(mesh)[order]
    assert unculled.tolist() == [False] * (n // 2) + [True] * (n // 2) + [False] * 2  # then the structure
    runs = render_gl.material_runs(mesh, mesh.faces[order], unculled)
    assert [(m, c // 3) for m, _, c in runs] == [(Material.TEXTURED, n // 2), (Material.TEXTURED, n // 2),
                                                 (Material.PLASTER, 2)]
    assert [g[3] for g in render_gl.cull_groups(-2, runs, unculled)] == [False, True, False]
    box = dataclasses.replace(_textured_cube(None), material=np.full(24, Material.PLAIN, np.uint8))
    # no unculled faces (a primitive box): the order of before, objects then walls
    assert render_gl.occluders_order(SceneMesh.concatenate([wall, box])).tolist() == [*range(2, 2 + n), 0, 1]


def test_textured_faces_without_a_texture_draw_with_the_plain_program():
    near = quad(2.0, 0.5, Material.TEXTURED, _checker(4, 64))
    far = quad(3.0, 1.5, Material.TEXTURED, None)  # an MTL-coloured part: layer -1
    mesh = SceneMesh.concatenate([far, near])
    assert mesh.layer.tolist() == [-1] * 4 + [0] * 4
    order = render_gl.occluders_order(mesh)
    assert order.tolist() == [0, 1, 2, 3]  # untextured first, then textured (both unculled)
    runs = render_gl.material_runs(mesh, mesh.faces[order], render_gl.draw_codes(mesh)[order])
    assert [m for m, _, _ in runs] == [Material.PLAIN, Material.TEXTURED]
    with _gl(mesh, cull_back_faces=True) as gl, _gl(mesh, per_material=False) as generic:
        rgb, depth, _ = gl.render(POSE)
        ref, ref_depth, _ = generic.render(POSE)  # vertex colours everywhere
    behind = np.abs(depth - 3.0) < 1e-3
    assert behind.sum() > 300
    np.testing.assert_array_equal(depth, ref_depth)
    assert np.abs(rgb[behind].astype(int) - ref[behind]).max() <= 1  # the folds' last-bit rounding
