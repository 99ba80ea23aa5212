"""A house mesh as glTF (GLB) in habitat-sim's frame: the visual scene and the semantic mesh.

Frame. compassnav is z up with the ground plane (x, y) (docs/architecture.md); glTF and
habitat-sim's HM3D stages are y up with ``front`` -z (the dataset config says so with
``"up": [0, 1, 0], "front": [0, 0, -1]``). A point crosses the boundary as
``habitat = HABITAT_FROM_COMPASSNAV @ ours``, i.e. ``[x, y, z] -> [x, z, -y]``: the same
map :mod:`compassnav.sim.frames` applies to episode positions, so an episode's start and
the mesh agree. The matrix is a proper rotation (-90 degrees about x, determinant +1), so
triangle winding and normals stay outward; normals take the same matrix.

Visual GLB. One primitive holds every untextured triangle with its per-vertex colour
(``COLOR_0``, the colour the renderers draw); each texture layer of the catalog models is
one more primitive whose material samples that image (PNG, embedded; glTF's default
REPEAT sampler, as the gl renderer's). Every material is non-metallic, fully rough and
double-sided (the gl renderer never culls catalog faces; walls are closed boxes). The
procedural surface patterns (wood, tile, carpet) are drawn by compassnav's renderers from
world coordinates and are not baked: those faces carry their base colour only.

Semantic GLB. The same triangles, each vertex coloured exactly with its instance's
``semantic.txt`` colour (:mod:`~compassnav.sim.habitat_export.semantic`), one primitive,
no texture: habitat-sim maps a vertex colour to its instance id through the txt
(``has_semantic_textures: false`` in the dataset config).
"""

from __future__ import annotations

import numpy as np
import trimesh
from PIL import Image

from compassnav.sim.mesh import SceneMesh

HABITAT_FROM_COMPASSNAV = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Rotation taking compassnav's z-up world to habitat's y-up one: [x, y, z] -> [x, z, -y]."""


def to_habitat_frame(points: np.ndarray) -> np.ndarray:
    """(N, 3) compassnav points or directions -> habitat's frame (float64)."""
    return np.asarray(points, dtype=np.float64) @ HABITAT_FROM_COMPASSNAV.T


def from_habitat_frame(points: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_habitat_frame`."""
    return np.asarray(points, dtype=np.float64) @ HABITAT_FROM_COMPASSNAV


def _material(image: Image.Image | None = None) -> trimesh.visual.material.PBRMaterial:
    return trimesh.visual.material.PBRMaterial(
        baseColorFactor=[255, 255, 255, 255], baseColorTexture=image,
        metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True,
    )


def _submesh(mesh: SceneMesh, faces: np.ndarray, name: str, normals: bool = True) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The triangles ``faces`` (rows of ``mesh.faces``) as a trimesh with its own compact
    vertex list, in habitat's frame; returns (trimesh, vertex indices into ``mesh``)."""
    used, inverse = np.unique(faces.ravel(), return_inverse=True)
    tri = trimesh.Trimesh(
        vertices=to_habitat_frame(mesh.positions[used]).astype(np.float32),
        faces=inverse.reshape(-1, 3),
        vertex_normals=to_habitat_frame(mesh.normals[used]).astype(np.float32) if normals else None,
        process=False, validate=False,
    )
    tri.metadata["name"] = name
    return tri, used


def _rgba(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.uint8).reshape(-1, 3)
    return np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)


def face_layers(mesh: SceneMesh) -> np.ndarray:
    """(F,) texture layer of each triangle (-1: untextured). A triangle is textured when its
    first vertex is; the flattener gives all of a part's vertices one layer."""
    if mesh.layer is None or not mesh.textures:
        return np.full(mesh.num_triangles, -1, np.int64)
    return np.asarray(mesh.layer, dtype=np.int64)[mesh.faces[:, 0]]


def visual_scene(mesh: SceneMesh) -> trimesh.Scene:
    """The visual scene: one vertex-coloured primitive plus one per texture layer."""
    scene = trimesh.Scene()
    layers = face_layers(mesh)
    plain = mesh.faces[layers < 0]
    if len(plain):
        tri, used = _submesh(mesh, plain, "vertex_colors")
        tri.visual = trimesh.visual.TextureVisuals(material=_material())
        tri.visual.vertex_attributes["color"] = _rgba(mesh.colors[used])
        scene.add_geometry(tri, geom_name="vertex_colors", node_name="vertex_colors")
    for k in np.unique(layers[layers >= 0]):
        tri, used = _submesh(mesh, mesh.faces[layers == k], f"texture_{k}")
        image = Image.fromarray(np.ascontiguousarray(mesh.textures[int(k)][..., :3]))
        tri.visual = trimesh.visual.TextureVisuals(uv=np.asarray(mesh.uv, np.float64)[used], material=_material(image))
        scene.add_geometry(tri, geom_name=f"texture_{k}", node_name=f"texture_{k}")
    return scene


def semantic_scene(mesh: SceneMesh, vertex_instance: np.ndarray, colors: dict[int, tuple[int, int, int]]) -> trimesh.Scene:
    """The semantic scene: every vertex coloured with ``colors[vertex_instance[v]]``."""
    ids = np.asarray(vertex_instance, dtype=np.int64)
    table = np.zeros((int(ids.max(initial=0)) + 1, 3), np.uint8)
    for i, rgb in colors.items():
        if i <= ids.max(initial=0):
            table[i] = rgb
    missing = sorted(set(np.unique(ids).tolist()) - set(colors))
    if missing:
        raise ValueError(f"semantic mesh: instances {missing[:10]} have no colour")
    scene = trimesh.Scene()
    if mesh.num_triangles:
        tri, used = _submesh(mesh, mesh.faces, "semantic", normals=False)  # flat ids: no shading
        tri.visual = trimesh.visual.TextureVisuals(material=_material())
        tri.visual.vertex_attributes["color"] = _rgba(table[ids[used]])
        scene.add_geometry(tri, geom_name="semantic", node_name="semantic")
    return scene


def write_glb(scene: trimesh.Scene, path, normals: bool = True) -> int:
    """Write ``scene`` as binary glTF (with vertex normals unless ``normals`` is false);
    returns the bytes written."""
    data = scene.export(file_type="glb", include_normals=normals)
    with open(path, "wb") as f:
        f.write(data)
    return len(data)
