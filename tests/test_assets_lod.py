"""The catalog models' level of detail and their disk cache (issue 19: throughput).

The simplification must keep what a model looks like (its extent, its texture's colours,
sharp edges sharp) at a fraction of its triangles, the same way every time; the cache
must give back exactly what was put, never a stale or broken model, and never stop a run
it cannot write to.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh

from compassnav.sim.assets import AssetLibrary, catalogs_installed
from compassnav.sim.assets.catalog import CatalogModel
from compassnav.sim.assets.flatten import vertex_colors
from compassnav.sim.assets.loader import AssetMesh, MeshPart
from compassnav.sim.assets.lod import LOD_METHOD, lod_name, simplify
from compassnav.sim.assets.model_cache import ModelCache, cache_key
from compassnav.sim.assets.source import check_installed_source, mixed_sources

MODEL = CatalogModel("Test", 0, "Test#thing", "thing", "Bedroom", "thing.obj", 1.0, 1.0, 1.0, 0.0, "someone", None,
                     False, True, "", None)  # fmt: skip


def _part(mesh: trimesh.Trimesh, texture: np.ndarray | None = None) -> MeshPart:
    pos = np.asarray(mesh.vertices, np.float32)
    uv = None if texture is None else (pos[:, :2] - pos[:, :2].min(0)) / np.ptp(pos[:, :2], axis=0)
    return MeshPart(pos, np.asarray(mesh.vertex_normals, np.float32), None if uv is None else uv.astype(np.float32),
                    np.asarray(mesh.faces, np.uint32), (200, 100, 50), 1.0, texture, None if texture is None else "t.png")


def _split_box() -> trimesh.Trimesh:
    """A finely tessellated box with its vertices split per face, as an OBJ reader gives them."""
    box = trimesh.creation.box((0.8, 0.5, 0.4)).subdivide_to_size(0.02)
    return trimesh.Trimesh(box.vertices[box.faces].reshape(-1, 3), np.arange(len(box.faces) * 3).reshape(-1, 3),
                           process=False)  # fmt: skip


def _halves_texture() -> np.ndarray:
    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:, :32] = (220, 30, 30)  # u < 0.5: red; u >= 0.5: blue
    tex[:, 32:] = (30, 30, 220)
    return tex


def test_simplify_keeps_extent_sharp_edges_and_budget() -> None:
    box = _split_box()
    asset = AssetMesh(MODEL, (_part(box),))
    assert asset.num_triangles > 5000
    out = simplify(asset, 600)
    assert out.num_triangles <= 600
    assert np.allclose(out.bounds, asset.bounds, atol=1e-4)  # a box collapses onto its own planes
    p = out.parts[0]
    assert p.faces.max() < len(p.positions) and np.allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-5)
    # faces meet at 90 deg: normals stay axis-aligned (within ~10 deg; smoothed they would be 45 deg off)
    assert np.all(np.abs(p.normals).max(axis=1) > 0.98)
    again = simplify(asset, 600)
    for a, b in zip(again.parts, out.parts, strict=True):  # the same every time
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.faces, b.faces)
    assert simplify(asset, 10**6) is asset  # within the budget: unchanged


def test_simplify_keeps_the_texture_where_it_was() -> None:
    sphere = trimesh.creation.icosphere(5, radius=0.5)  # 20k faces; uv = planar projection of x, y
    asset = AssetMesh(MODEL, (_part(sphere, _halves_texture()),))
    out = simplify(asset, 800)
    assert out.num_triangles <= 800
    p = out.parts[0]
    assert p.texture is asset.parts[0].texture and p.uv is not None and len(p.uv) == len(p.positions)
    colours = vertex_colors(p).astype(int)
    red, blue = colours[:, 0] > colours[:, 2], colours[:, 2] > colours[:, 0]
    # a vertex's texture coordinate still says which side of the sphere it is on
    assert np.all(p.positions[red, 0] < 0.02) and np.all(p.positions[blue, 0] > -0.02)
    assert 0.4 < red.mean() < 0.6


def test_small_parts_are_kept_whole() -> None:
    tiny = _part(trimesh.creation.box((0.1, 0.1, 0.1)))  # 12 triangles
    big = _part(_split_box())
    out = simplify(AssetMesh(MODEL, (tiny, big)), 300)
    kept = out.parts[0]
    assert np.array_equal(kept.faces, tiny.faces) and np.allclose(kept.positions, tiny.positions, atol=1e-6)
    assert out.parts[1].faces.shape[0] < big.faces.shape[0]


def test_lod_name_says_method_budget_and_library() -> None:
    name = lod_name(1500)
    assert name.startswith(f"{LOD_METHOD}:1500:pymeshlab-") and lod_name(None) is None


def test_cache_round_trip_and_keys(tmp_path) -> None:
    asset = simplify(AssetMesh(MODEL, (_part(_split_box()), _part(trimesh.creation.icosphere(3), _halves_texture()))), 500)
    cache = ModelCache(tmp_path)
    key = cache_key("archive-sha", MODEL, lod_name(500))
    assert cache.get(key, MODEL) is None and cache.misses == 1
    cache.put(key, asset)
    back = cache.get(key, MODEL)
    assert cache.hits == 1 and back.model is MODEL and len(back.parts) == 2
    for a, b in zip(asset.parts, back.parts, strict=True):
        for name in ("positions", "normals", "faces", "uv", "texture"):
            x, y = getattr(a, name), getattr(b, name)
            assert (x is None and y is None) or np.array_equal(x, y), name
        assert (a.color, a.opacity, a.texture_name) == (b.color, b.opacity, b.texture_name)
    # anything the arrays depend on changes the name
    other = CatalogModel(**{**MODEL.__dict__, "width": 2.0})
    assert len({key, cache_key("archive-sha2", MODEL, lod_name(500)), cache_key("archive-sha", other, lod_name(500)),
                cache_key("archive-sha", MODEL, lod_name(400)), cache_key("archive-sha", MODEL, None)}) == 5
    assert [p.name for p in tmp_path.iterdir()] == [f"{key}.npz"]  # no temporary left behind


def test_a_broken_cache_file_is_rebuilt_and_an_unwritable_cache_costs_only_time(tmp_path, caplog) -> None:
    asset = AssetMesh(MODEL, (_part(_split_box()),))
    cache = ModelCache(tmp_path)
    key = cache_key("a", MODEL, None)
    cache.put(key, asset)
    path = tmp_path / f"{key}.npz"
    path.write_bytes(path.read_bytes()[:200])  # truncated by a crash or a full disk
    assert cache.get(key, MODEL) is None and cache.unreadable == 1
    assert "cannot be read" in caplog.text
    cache.put(key, asset)
    assert cache.get(key, MODEL) is not None
    if os.geteuid() == 0:
        blocked = tmp_path / "file"
        blocked.write_text("not a folder")
        ro = ModelCache(blocked / "models")  # mkdir fails even for root
    else:
        ro_dir = tmp_path / "ro"
        ro_dir.mkdir(mode=0o500)
        ro = ModelCache(ro_dir)
    ro.put(key, asset)
    assert ro.write_error is not None and "cannot write" in caplog.text
    ro.put(key, asset)  # warned once, then quiet


def test_the_level_of_detail_is_part_of_the_source() -> None:
    catalog = {"kind": "sweethome3d", "digest": "d", "map_digest": "m", "catalogs": {}}
    assert mixed_sources({**catalog, "lod": lod_name(1500)}, {**catalog, "lod": lod_name(1000)})
    assert mixed_sources({**catalog, "lod": lod_name(1500)}, catalog)  # full meshes vs a level of detail
    assert mixed_sources(catalog, dict(catalog)) is None


@pytest.mark.skipif(not catalogs_installed(), reason="Debian package sweethome3d-furniture is not installed")
def test_a_real_model_simplified_from_the_library_and_from_its_cache(tmp_path) -> None:
    full = AssetLibrary.installed()
    lod = AssetLibrary.installed(max_triangles=1500, cache=ModelCache(tmp_path))
    plant = "Blend Swap CC-BY#spatifilum"  # 128k triangles, textured leaves
    a, b = full.mesh(plant), lod.mesh(plant)
    assert a.num_triangles > 100_000 and b.num_triangles <= 1600
    assert np.allclose(a.bounds, b.bounds, atol=0.03)  # metres: the plant keeps its size
    assert any(p.texture is not None for p in b.parts)
    again = AssetLibrary.installed(max_triangles=1500, cache=ModelCache(tmp_path))
    c = again.mesh(plant)
    assert again.cache.hits == 1 and all(np.array_equal(p.positions, q.positions) for p, q in zip(b.parts, c.parts, strict=True))
    record = lod.source().as_dict()
    assert record["lod"] == lod_name(1500) and "lod" not in full.source().as_dict()
    assert check_installed_source(record) is None  # credits do not depend on the triangles


def _build_house_in_a_process(cache_dir: str) -> str:
    os.environ["COMPASSNAV_CACHE_DIR"] = cache_dir
    from compassnav.data.provenance import house_digest
    from compassnav.sim.config import HouseConfig
    from compassnav.sim.procedural.house import generate_house

    h = generate_house(3, HouseConfig(furniture="catalog"))
    return house_digest(h.navgrid, h.mesh)


@pytest.mark.slow
@pytest.mark.skipif(not catalogs_installed(), reason="Debian package sweethome3d-furniture is not installed")
def test_two_processes_filling_one_empty_cache_agree_and_leave_it_whole(tmp_path) -> None:
    """Two workers start on an empty cache at once, both simplify the same models and write
    them: each file is whole (written by rename), and a third process reading only the cache
    builds the same house."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        first, second = pool.map(_build_house_in_a_process, [str(tmp_path)] * 2)
    files = sorted((tmp_path / "models").iterdir())
    assert first == second and files and all(f.suffix == ".npz" for f in files)  # no temporaries left
    for f in files:
        with np.load(f, allow_pickle=False) as data:
            assert "meta" in data.files
    with ctx.Pool(1) as pool:
        (third,) = pool.map(_build_house_in_a_process, [str(tmp_path)])
    assert third == first and sorted((tmp_path / "models").iterdir()) == files  # read, not rebuilt


def test_a_part_the_collapse_cannot_shape_is_kept_as_made() -> None:
    """A part of degenerate triangles (every vertex on one point) has nothing to collapse
    to: it stays as the artist made it and the rest of the model is simplified."""
    sphere = _part(trimesh.creation.icosphere(4))
    flat = MeshPart(np.zeros_like(sphere.positions), sphere.normals, None, sphere.faces, (1, 2, 3), 1.0, None, None)
    out = simplify(AssetMesh(MODEL, (flat, sphere)), 400)
    assert np.array_equal(out.parts[0].faces, flat.faces) and len(out.parts[1].faces) < len(sphere.faces)


@pytest.mark.skipif(not catalogs_installed(), reason="Debian package sweethome3d-furniture is not installed")
def test_what_is_derived_from_a_model_is_made_once_and_kept_with_its_library(tmp_path) -> None:
    made: list[str] = []

    def make(tag: str):
        made.append(tag)
        return object()

    one = AssetLibrary.installed(max_triangles=1500, cache=ModelCache(tmp_path))
    other = AssetLibrary.installed(max_triangles=1500, cache=ModelCache(tmp_path))
    a = one.derived(("thing", "m"), lambda: make("one"))
    assert one.derived(("thing", "m"), lambda: make("again")) is a
    b = other.derived(("thing", "m"), lambda: make("other"))
    assert b is not a and made == ["one", "other"]  # per key, per library
    assert one.derived(("thing", "n"), lambda: make("n")) is not a and made[-1] == "n"
