"""Reading catalogs and loading models, on synthetic .sh3f archives the tests build."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest
from tests.sh3f_fixtures import BOX_OBJ, COPYRIGHT, Piece, make_install, write_sh3f

from compassnav.sim.assets import (
    AssetConfig,
    AssetError,
    attribution_lines,
    catalogs_installed,
    load_model,
    read_catalog_licences,
    read_catalogs,
    to_scene_mesh,
    vertex_colors,
)
from compassnav.sim.mesh import SceneMesh


def _config(folder, copyright_file) -> AssetConfig:
    return AssetConfig(catalog_dir=folder, copyright_file=copyright_file)


def _catalog(tmp_path, **kw):
    return read_catalogs(_config(*make_install(tmp_path, **kw)))


def test_entries_sizes_licences_and_digest(tmp_path):
    cat = _catalog(tmp_path)
    assert sorted(cat.infos) == ["Alpha", "Beta"]
    assert cat.infos["Alpha"].licence.licence.spdx == "CC-BY-3.0"
    assert cat.infos["Beta"].licence.licence.spdx == "CC0-1.0"
    assert cat.infos["Beta"].licence.copyright == "2021, Beta Maker and friends"
    assert cat.infos["Alpha"].title == "Alpha catalog"
    (box,) = [m for m in cat.models if m.catalog == "Alpha"]
    assert (box.id, box.name, box.category, box.member) == ("Alpha#box1", "Box", "Bathroom", "box/box.obj")
    assert box.size_m == pytest.approx((0.4, 0.8, 1.0))  # (depth, width, height) in metres
    assert box.creator == "Jane Doe" and not box.door_or_window and box.model_rotation is None
    assert cat.skipped == ()
    assert len(cat.digest) == 64 and cat.digest == _catalog(tmp_path / "again").digest
    # one changed byte in one archive changes the digest
    other = tmp_path / "changed"
    folder, cr = make_install(other, alpha=[Piece(width="81")])
    assert read_catalogs(_config(folder, cr)).digest != cat.digest
    assert catalogs_installed(_config(folder, cr))
    assert not catalogs_installed(_config(tmp_path / "nowhere", cr))


def test_bad_entries_are_skipped_and_counted(tmp_path):
    pieces = [Piece(), Piece(width=""), Piece(fields={"model": "/nope/box.obj"}), Piece(height="-3")]
    cat = _catalog(tmp_path, alpha=pieces)
    assert [m.index for m in cat.models if m.catalog == "Alpha"] == [1]
    reasons = {s.index: s.reason for s in cat.skipped}
    assert sorted(reasons) == [2, 3, 4]
    assert "width" in reasons[2] and "nope/box.obj" in reasons[3] and "not positive" in reasons[4]


@pytest.mark.parametrize("damage", ["missing_dir", "empty_dir", "truncated", "not_zip", "no_properties"])
def test_unreadable_catalog_raises_naming_the_file(tmp_path, damage):
    folder, cr = make_install(tmp_path)
    alpha = folder / "Alpha.sh3f"
    if damage == "missing_dir":
        folder = tmp_path / "absent"
    elif damage == "empty_dir":
        for p in folder.iterdir():
            p.unlink()
    elif damage == "truncated":
        alpha.write_bytes(alpha.read_bytes()[: alpha.stat().st_size // 2])
    elif damage == "not_zip":
        alpha.write_bytes(b"this is not a zip archive")
    else:
        with zipfile.ZipFile(alpha, "w") as z:
            z.writestr("box/box.obj", BOX_OBJ)
    with pytest.raises(AssetError) as e:
        read_catalogs(_config(folder, cr))
    expected = str(folder) if damage in ("missing_dir", "empty_dir") else str(alpha)
    assert e.value.path == expected


def test_copyright_must_license_every_catalog(tmp_path):
    folder, cr = make_install(tmp_path)
    cr.write_text(COPYRIGHT.replace("Files: Beta/*", "Files: Gamma/*"), encoding="utf-8")
    with pytest.raises(AssetError, match="no licence paragraph for Beta") as e:
        read_catalogs(_config(folder, cr))
    assert e.value.path == str(cr)
    cr.write_text(COPYRIGHT.replace("License: CC0", "License: GPL-2+"), encoding="utf-8")
    with pytest.raises(AssetError, match="unknown licence 'GPL-2\\+'"):
        read_catalog_licences(cr)
    with pytest.raises(AssetError) as e:
        read_catalog_licences(tmp_path / "no-such-file")
    assert e.value.path == str(tmp_path / "no-such-file")


def _load(tmp_path, piece=None, files=None, **kw):
    folder, cr = make_install(tmp_path)
    if piece is not None or files is not None:
        write_sh3f(folder / "Alpha.sh3f", [piece or Piece()], files=files)
    cat = read_catalogs(_config(folder, cr))
    (model,) = [m for m in cat.models if m.catalog == "Alpha"]
    return load_model(folder / "Alpha.sh3f", model, **kw), folder / "Alpha.sh3f"


def test_model_is_sized_centred_and_faces_plus_x(tmp_path):
    asset, _ = _load(tmp_path)
    lo, hi = asset.bounds
    np.testing.assert_allclose(lo, [-0.2, -0.4, 0.0], atol=1e-6)
    np.testing.assert_allclose(hi, [0.2, 0.4, 1.0], atol=1e-6)
    front = next(p for p in asset.parts if p.texture is not None)
    # the OBJ's +z face (Sweet Home 3D's front) is the project's +x face, normals out
    np.testing.assert_allclose(front.positions[:, 0], 0.2, atol=1e-6)
    np.testing.assert_allclose(front.normals, np.tile([1.0, 0.0, 0.0], (len(front.normals), 1)), atol=1e-6)
    assert front.texture.shape == (8, 8, 3) and front.texture_name == "front.png"
    body = next(p for p in asset.parts if p.texture is None)
    assert body.color == (128, 64, 0) and body.uv is None
    assert asset.num_triangles == 12 and asset.missing_textures == ()


def test_model_rotation_is_applied_before_sizing(tmp_path):
    # the same box exported z-up (y and z swapped, z negated): the catalog rotation
    # "1 0 0 0 0 1 0 -1 0" turns it back, so the result equals the y-up box
    z_up = []
    for line in BOX_OBJ.splitlines():
        if line.startswith("v "):
            x, y, z = (float(v) for v in line.split()[1:])
            line = f"v {x} {-z} {y}"
        z_up.append(line)
    piece = Piece(fields={"modelRotation": "1 0 0 0 0 1 0 -1 0"})
    rotated, _ = _load(tmp_path / "r", piece=piece, files={"box/box.obj": "\n".join(z_up).encode()})
    plain, _ = _load(tmp_path / "p")
    for a, b in zip(rotated.parts, plain.parts, strict=True):
        np.testing.assert_allclose(np.sort(a.positions, axis=0), np.sort(b.positions, axis=0), atol=1e-6)


def test_missing_texture_is_an_error_or_diffuse_when_asked(tmp_path):
    with pytest.raises(AssetError, match="not in the archive") as e:
        _load(tmp_path / "a", files={"box/front.png": None})
    assert e.value.path.endswith("Alpha.sh3f!/box/front.png")
    asset, _ = _load(tmp_path / "b", files={"box/front.png": None}, missing_textures="diffuse")
    assert asset.missing_textures == ("box/front.png",)
    assert all(p.texture is None for p in asset.parts)
    assert sorted(p.color for p in asset.parts) == [(128, 64, 0), (204, 204, 204)]


def test_missing_mtl_is_always_an_error(tmp_path):
    with pytest.raises(AssetError, match="material library") as e:
        _load(tmp_path, files={"box/box.mtl": None}, missing_textures="diffuse")
    assert e.value.path.endswith("Alpha.sh3f!/box/box.mtl")


@pytest.mark.parametrize("obj", [b"this is not an OBJ at all\n", b"mtllib box.mtl\nv 0 0 0\nv 1 0 0\nf 1 2 9\n", b""])
def test_broken_obj_raises_naming_it(tmp_path, obj):
    with pytest.raises(AssetError) as e:
        _load(tmp_path, files={"box/box.obj": obj})
    assert e.value.path.endswith("Alpha.sh3f!/box/box.obj")


def test_undecodable_texture_raises_naming_it(tmp_path):
    with pytest.raises(AssetError, match="cannot be decoded") as e:
        _load(tmp_path, files={"box/front.png": b"\x89PNG\r\n\x1a\n broken"})
    assert e.value.path.endswith("Alpha.sh3f!/box/front.png")


def test_vertex_colours_follow_the_texture_and_placement_turns_the_front(tmp_path):
    asset, _ = _load(tmp_path)
    front = next(p for p in asset.parts if p.texture is not None)
    colours = vertex_colors(front)
    left = front.uv[:, 0] < 0.5
    assert (colours[left] == [255, 0, 0]).all() and (colours[~left] == [0, 0, 255]).all()
    placed = to_scene_mesh(asset, 7, 3.0, -2.0, math.pi / 2, z=0.42)
    assert isinstance(placed, SceneMesh) and placed.num_triangles == 12
    assert set(placed.instance.tolist()) == {7}
    lo, hi = placed.positions.min(axis=0), placed.positions.max(axis=0)
    # turned a quarter left: depth now along y, the front (+x) now facing +y
    np.testing.assert_allclose(lo, [3.0 - 0.4, -2.0 - 0.2, 0.42], atol=1e-5)
    np.testing.assert_allclose(hi, [3.0 + 0.4, -2.0 + 0.2, 1.42], atol=1e-5)
    facing = np.all(np.isclose(placed.normals, [0.0, 1.0, 0.0], atol=1e-5), axis=1)
    assert facing.sum() >= 3  # the front face's vertices
    np.testing.assert_allclose(placed.positions[facing, 1], -2.0 + 0.2, atol=1e-5)


def test_attribution_lines_credit_cc_by_and_mark_cc0(tmp_path):
    cat = _catalog(tmp_path)
    lines = attribution_lines(cat, list(cat.models) * 2)  # duplicates collapse
    assert lines == sorted(lines) and len(lines) == 2
    alpha = next(line for line in lines if "Alpha#" in line)
    beta = next(line for line in lines if "Beta#" in line)
    assert '"Box" (Alpha#box1) by Jane Doe, Alpha catalog, CC BY 3.0 https://creativecommons.org/licenses/by/3.0/' in alpha
    assert "no attribution required" not in alpha
    assert "CC0 1.0" in beta and "no attribution required" in beta
