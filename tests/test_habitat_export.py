"""Procedural houses out as a habitat scene dataset (issue 20, item 4: `sim export-scene`).

Checks what a habitat importer relies on: the visual GLB holds the house's triangles in
habitat's y-up frame; the semantic GLB's vertex colours are exactly the semantic.txt's,
one instance each; the episode content file loads with compassnav's own reader and with
habitat-lab's keys only; the layout and the dataset config name every file. Primitives
houses, seeded; the catalog test skips where no catalog is installed.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.sim.assets import catalogs_installed
from compassnav.sim.config import HouseConfig, SimConfig
from compassnav.sim.episode_files import load_episodes
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.frames import to_habitat_position
from compassnav.sim.habitat_export import (
    HABITAT_FROM_COMPASSNAV,
    MANIFEST,
    export_scenes,
    from_habitat_frame,
    read_semantic_colors,
    read_semantic_txt,
    scene_folder,
    scene_stem,
)
from compassnav.sim.habitat_export.semantic import HEADER, annotate, instance_color
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.procedural.simulator import build_house

SPLIT, INDEX, EPISODES, SEED = "val", 2, 4, 7
CONFIG = SimConfig()  # primitives furniture: runs without the catalogs
POSITION_TOL = 1e-5  # float32 vertices

# habitat-lab's attrs classes (object_nav_task.py, nav.py, core/dataset.py): the keys each accepts
EPISODE_KEYS = {"episode_id", "scene_id", "scene_dataset_config", "additional_obj_config_paths", "start_position",
                "start_rotation", "info", "goals", "start_room", "shortest_paths", "object_category"}
GOAL_KEYS = {"position", "radius", "object_id", "object_name", "object_name_id", "object_category", "room_id",
             "room_name", "view_points"}
VIEW_POINT_KEYS = {"agent_state", "iou"}


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("export") / "cnhouses"
    report = export_scenes(out, SPLIT, 1, CONFIG, episodes_per_scene=EPISODES, seed=SEED, scene_offset=INDEX)
    return out, report


@pytest.fixture(scope="module")
def house():
    return build_house(scene_id(SPLIT, INDEX), CONFIG)


def _scene_dir(out: Path) -> Path:
    return out / SPLIT / scene_folder(SPLIT, INDEX)


def _load(path: Path) -> list[trimesh.Trimesh]:
    scene = trimesh.load(path, file_type="glb", force="scene", process=False)
    for node in scene.graph.nodes_geometry:  # the export places every primitive at the origin
        assert np.allclose(scene.graph[node][0], np.eye(4))
    return list(scene.geometry.values())


def test_frame_matrix_is_a_rotation_and_agrees_with_the_episode_frame() -> None:
    assert np.allclose(HABITAT_FROM_COMPASSNAV @ HABITAT_FROM_COMPASSNAV.T, np.eye(3))
    assert np.isclose(np.linalg.det(HABITAT_FROM_COMPASSNAV), 1.0)  # winding and normals kept
    p = np.array([1.5, -2.0, 0.7])
    assert np.allclose(HABITAT_FROM_COMPASSNAV @ p, to_habitat_position(p[:2], p[2]))


def test_layout_and_dataset_config(exported) -> None:
    out, report = exported
    stem = scene_stem(SPLIT, INDEX)
    d = _scene_dir(out)
    for f in (f"{stem}.glb", f"{stem}.semantic.glb", f"{stem}.semantic.txt"):
        assert (d / f).is_file() and (d / f).stat().st_size > 0
    assert (out / "episodes/objectnav/val/val.json.gz").is_file()
    assert (out / f"episodes/objectnav/val/content/{stem}.json.gz").is_file()
    assert (out / MANIFEST).is_file()
    cfg = json.loads((out / "cnhouses.scene_dataset_config.json").read_text())
    stage = cfg["stages"]
    assert stage["default_attributes"]["up"] == [0, 1, 0] and stage["default_attributes"]["front"] == [0, 0, -1]
    assert stage["paths"][".glb"] == [f"{SPLIT}/{scene_folder(SPLIT, INDEX)}/{stem}.glb"]
    for p in stage["paths"][".glb"]:  # each stage's semantic files, as habitat-sim expands the tag
        glb = out / p
        assert glb.is_file()
        name = glb.name.split(".")[0]
        for key in ("semantic_asset", "semantic_descriptor_filename"):
            expanded = stage["default_attributes"][key].replace("%%CONFIG_NAME_AS_ASSET_FILENAME%%", name)
            assert (glb.parent / expanded).is_file()
    assert {"objects", "scene_instances", "semantic_scene_descriptor_instances"} <= set(cfg)
    assert report.scenes[0].habitat_scene_id == f"cnhouses/{SPLIT}/{scene_folder(SPLIT, INDEX)}/{stem}.glb"


def test_visual_glb_has_the_house_triangles_in_habitat_frame(exported, house) -> None:
    out, _ = exported
    meshes = _load(_scene_dir(out) / f"{scene_stem(SPLIT, INDEX)}.glb")
    assert sum(len(m.faces) for m in meshes) == house.mesh.num_triangles
    pts = np.concatenate([m.vertices for m in meshes])
    ours = from_habitat_frame(pts)
    assert np.allclose(ours.min(axis=0), house.mesh.positions.min(axis=0), atol=POSITION_TOL)
    assert np.allclose(ours.max(axis=0), house.mesh.positions.max(axis=0), atol=POSITION_TOL)
    assert np.isclose(pts[:, 1].min(), 0.0, atol=POSITION_TOL)  # floor at height 0, y up
    assert np.isclose(pts[:, 1].max(), house.config.wall_height, atol=POSITION_TOL)
    # untextured faces carry the renderers' vertex colours
    colours = {tuple(c) for m in meshes for c in np.asarray(m.visual.vertex_attributes["color"])[:, :3]}
    assert colours == {tuple(c) for c in house.mesh.colors}


def test_semantic_glb_colours_are_the_txt_colours(exported, house) -> None:
    out, _ = exported
    d, stem = _scene_dir(out), scene_stem(SPLIT, INDEX)
    text = (d / f"{stem}.semantic.txt").read_text()
    assert text.splitlines()[0] == HEADER
    instances = read_semantic_txt(text)
    colours = read_semantic_colors(text)
    assert len({c for c in colours.values()}) == len(colours)  # one colour per instance
    assert (0, 0, 0) not in colours.values()  # black is habitat's Unknown
    by_colour = {c: i for i, c in colours.items()}
    (mesh,) = _load(d / f"{stem}.semantic.glb")
    rgba = np.asarray(mesh.visual.vertex_attributes["color"])
    assert (rgba[:, 3] == 255).all()
    vertex_ids = np.array([by_colour[tuple(int(v) for v in c)] for c in rgba[:, :3]])  # KeyError: a stray colour
    assert set(vertex_ids.tolist()) == {inst.id for inst in instances}  # every txt instance has vertices
    face_ids = vertex_ids[mesh.faces]
    assert (face_ids == face_ids[:, :1]).all()  # flat: a triangle's vertices share their instance
    counts = dict(zip(*np.unique(face_ids[:, 0], return_counts=True), strict=True))
    expected, _ = annotate(house)
    assert counts == dict(zip(*np.unique(expected, return_counts=True), strict=True))
    for obj in house.objects:  # furniture keeps its SceneObject id, category in habitat's names
        assert counts[obj.id] == int((house.mesh.instance[house.mesh.faces[:, 0]] == obj.id).sum())
    cats = {inst.id: inst.category for inst in instances}
    assert {cats[o.id] for o in house.objects if o.category == "potted_plant"} <= {"plant"}
    assert {"floor", "ceiling", "wall"} <= set(cats.values())
    assert all(colours[i] == instance_color(i) for i in colours)


def test_episodes_load_with_the_project_reader_and_match_the_sampler(exported, house) -> None:
    out, report = exported
    content = out / f"episodes/objectnav/{SPLIT}/content/{scene_stem(SPLIT, INDEX)}.json.gz"
    loaded = load_episodes(content)
    sampled = sample_objectnav_episodes(scene_id(SPLIT, INDEX), house.navgrid, house.objects, EPISODES, SEED,
                                        CONFIG.episodes, success_distance=CONFIG.success_distance)
    assert len(loaded) == len(sampled) == EPISODES
    for got, want in zip(loaded, sampled, strict=True):
        assert got.scene_id == report.scenes[0].habitat_scene_id
        assert np.allclose([got.start.x, got.start.y], [want.start.x, want.start.y], atol=1e-9)
        assert np.isclose(got.start.yaw, want.start.yaw, atol=1e-9)
        assert got.goal_category == want.goal_category
        assert sorted(got.goal_object_ids) == sorted(want.goal_object_ids)
        assert np.allclose(np.sort(got.goal_view_points, axis=0), np.sort(want.goal_view_points, axis=0))
        assert np.isclose(got.geodesic_distance, want.geodesic_distance)
    with gzip.open(content, "rt") as f:
        doc = json.load(f)
    for ep in doc["episodes"]:  # habitat-lab builds these with attrs: no other keys allowed
        assert set(ep) <= EPISODE_KEYS
        assert len(ep["start_rotation"]) == 4 and ep["start_position"][1] == 0.0
        key = f"{Path(ep['scene_id']).name}_{ep['object_category']}"
        assert ep["info"]["closest_goal_object_id"] in {g["object_id"] for g in doc["goals_by_category"][key]}
    for goals in doc["goals_by_category"].values():
        for g in goals:
            assert set(g) == GOAL_KEYS and g["view_points"]
            assert all(set(vp) == VIEW_POINT_KEYS for vp in g["view_points"])
    with gzip.open(out / f"episodes/objectnav/{SPLIT}/{SPLIT}.json.gz", "rt") as f:
        top = json.load(f)
    assert top["episodes"] == [] and top["category_to_task_category_id"]["plant"] == 2
    assert set(top["category_to_task_category_id"]) == set(top["category_to_scene_annotation_category_id"])


def test_cli_writes_the_layout_and_refuses_bad_input(tmp_path) -> None:
    runner = CliRunner()
    out = tmp_path / "ds"
    args = ["sim", "export-scene", "--split", "test", "--scenes", "2", "--episodes", "2", "--furniture", "primitives",
            "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    for i in (0, 1):
        d = out / "test" / scene_folder("test", i)
        assert (d / f"{scene_stem('test', i)}.semantic.txt").is_file()
        assert len(load_episodes(out / f"episodes/objectnav/test/content/{scene_stem('test', i)}.json.gz")) == 2
    assert "wrote 2 scenes" in res.output
    again = runner.invoke(app, args)  # non-empty --out: refused, nothing touched
    assert again.exit_code == 2 and "--overwrite" in again.output
    assert runner.invoke(app, [*args, "--overwrite", "--scenes", "1"]).exit_code == 0
    assert not (out / "test" / scene_folder("test", 1)).exists()  # replaced, not merged
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    res = runner.invoke(app, [*args[:-1], str(other), "--overwrite"])
    assert res.exit_code == 2 and "not a previous export" in res.output and (other / "keep.txt").is_file()
    res = runner.invoke(app, ["sim", "export-scene", "--split", "nope", "--out", str(tmp_path / "n")])
    assert res.exit_code == 2 and "unknown split 'nope'" in res.output and not (tmp_path / "n").exists()
    res = runner.invoke(app, [*args[:-1], str(tmp_path / "f"), "--furniture", "boxes"])
    assert res.exit_code == 2 and "--furniture" in res.output
    assert not list(tmp_path.glob(".*partial*"))  # no half-written export left behind


@pytest.mark.skipif(not catalogs_installed(), reason="no Sweet Home 3D catalogs installed "
                    "(Debian: apt install sweethome3d-furniture)")
def test_catalog_house_exports_its_textures(tmp_path) -> None:
    config = SimConfig(house=HouseConfig(furniture="catalog"))
    report = export_scenes(tmp_path / "cat", SPLIT, 1, config, episodes_per_scene=1, scene_offset=INDEX)
    house = build_house(scene_id(SPLIT, INDEX), config)
    assert house.mesh.textures, "a catalog house shows textured models"
    meshes = _load(tmp_path / "cat" / report.scenes[0].folder / f"{scene_stem(SPLIT, INDEX)}.glb")
    assert sum(len(m.faces) for m in meshes) == house.mesh.num_triangles
    textured = [m for m in meshes if getattr(m.visual, "uv", None) is not None]
    used = np.unique(house.mesh.layer[house.mesh.faces[:, 0]])
    assert len(textured) == int((used >= 0).sum())
    for m in textured:
        image = np.asarray(m.visual.material.baseColorTexture)
        assert image.ndim == 3 and image.shape[2] >= 3
    assert (tmp_path / "cat" / "CREDITS.txt").read_text().strip()
