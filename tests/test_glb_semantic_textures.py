"""HM3D-Semantics v0.2 colours its semantic mesh by a texture (``has_semantic_textures``),
not per vertex: the glb backend reads either. An exported house's vertex-coloured semantic
mesh rewritten as a texture-annotated one (a palette image, each triangle's uv centroid on
its instance's colour) must give the same instance of every triangle; a triangle on an
unlisted texel (atlas padding) becomes structure and is counted.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from compassnav.sim.config import SimConfig
from compassnav.sim.glb.scene import read_scene, scene_files
from compassnav.sim.habitat_export import export_scenes

CFG = {"camera": {"res_factor": 8}, "renderer": "ray"}
BLOCK = 4  # texels a side per palette colour: a uv centroid lands well inside its block
PADDING_RGB = (7, 7, 7)  # not in any semantic.txt the exporter writes


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sem") / "ds"
    export_scenes(out, "val", 1, SimConfig(**CFG), episodes_per_scene=0)
    return next((out / "val").iterdir())


def _texture_annotated(src: Path, dst: Path, padded_faces: int = 0) -> None:
    """``src`` (vertex colours) rewritten as a textured semantic GLB at ``dst``: every face
    gets its own three vertices, all with the uv of its colour's palette block; the first
    ``padded_faces`` faces point at the padding colour instead."""
    scene = trimesh.load(str(src), force="scene", process=False)
    meshes = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        colors = np.asarray(geom.visual.vertex_attributes["color"], np.uint8)[:, :3][np.asarray(geom.faces)[:, 0]]
        meshes.append((trimesh.transform_points(np.asarray(geom.vertices), transform), np.asarray(geom.faces), colors))
    palette = sorted({tuple(c) for _, _, fc in meshes for c in fc.tolist()} | {PADDING_RGB})
    index = {c: k for k, c in enumerate(palette)}
    image = np.zeros((BLOCK, BLOCK * len(palette), 3), np.uint8)
    for c, k in index.items():
        image[:, k * BLOCK:(k + 1) * BLOCK] = c
    out = trimesh.Scene()
    left = padded_faces
    for v, f, fc in meshes:
        keys = [index[tuple(c)] for c in fc.tolist()]
        for i in range(min(left, len(keys))):
            keys[i] = index[PADDING_RGB]
        left -= min(left, len(keys))
        u = (np.asarray(keys, np.float64) + 0.5) / len(palette)
        uv = np.repeat(np.stack([u, np.full(len(u), 0.5)], axis=1), 3, axis=0)
        mesh = trimesh.Trimesh(v[f].reshape(-1, 3), np.arange(len(f) * 3).reshape(-1, 3), process=False)
        mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(image))
        out.add_geometry(mesh)
    out.export(str(dst))


def test_a_texture_annotated_semantic_mesh_gives_the_same_instances(folder, tmp_path) -> None:
    plain = read_scene(folder)
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    sem = scene_files(copy).semantic_glb
    _texture_annotated(folder / sem.name, sem)
    textured = read_scene(copy)
    assert np.array_equal(textured.face_instance, plain.face_instance)
    assert textured.notes == plain.notes  # nothing unlisted: no padding note
    assert len(np.unique(plain.face_instance)) > 10


def test_texels_the_txt_does_not_list_become_structure_and_are_counted(folder, tmp_path) -> None:
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    sem = scene_files(copy).semantic_glb
    _texture_annotated(folder / sem.name, sem, padded_faces=50)
    scene = read_scene(copy)
    assert any("atlas padding" in n and "semantic.txt" in n for n in scene.notes), scene.notes
    assert (scene.face_instance == 0).sum() >= (read_scene(folder).face_instance == 0).sum()
