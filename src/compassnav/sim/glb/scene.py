"""One scene directory in HM3D v0.2's layout read into compassnav's world: the visual mesh
as a :class:`~compassnav.sim.mesh.SceneMesh` (z up), every triangle's semantic instance,
and the instances as :class:`~compassnav.sim.types.SceneObject` candidates.

Files (``<id>`` = the folder's stem, the folder itself may be ``<index>-<id>`` as HM3D's and
``compassnav sim export-scene``'s are):

* ``<id>.glb``: the visual mesh, y up (habitat's stage frame). Vertex colours (``COLOR_0``)
  and base-colour textures (embedded PNG/JPEG) are kept: textured triangles carry their uv,
  layer and image as the catalog models do (:mod:`compassnav.sim.assets.flatten`).
  Basis-compressed textures (HM3D's ``.basis.glb``) cannot be decoded here: use the plain
  ``.glb`` release.
* ``<id>.semantic.glb``: the same surfaces, coloured with their instances' colours, either
  per vertex (``has_semantic_textures: false``, as the exporter writes them) or by a texture
  (``has_semantic_textures: true``, HM3D-Semantics v0.2's: each triangle's colour is the
  texel under its uv centroid, read unfiltered, since a filtered texel would blend two
  instances' colours). An unlisted vertex colour is an error naming it; an unlisted texel
  (atlas padding between islands) makes its triangles structure, counted in the notes.
  Colour ``000000`` is habitat's "Unknown": instance 0 (structure).
* ``<id>.semantic.txt``: ``HM3D Semantic Annotations``, then ``id,RRGGBB,"category",region``.

Frame: ``ours = from_habitat_frame(habitat)``, the inverse of the exporter's map
(:data:`~compassnav.sim.habitat_export.geometry.HABITAT_FROM_COMPASSNAV`).

Instances on the visual mesh: each visual triangle takes the instance of the semantic
triangle whose centroid is nearest its own (a KD-tree; for the exporter's files, and for
HM3D's, whose semantic mesh re-uses the visual triangles, the distance is 0); the share of
triangles matched farther than :data:`MATCH_TOLERANCE_M` is reported.

Categories: :data:`GOAL_CATEGORY_NAMES` maps the raw names (HM3D's free-text, lower-cased,
stripped) onto the paper's six goal categories; :data:`STRUCTURE_CATEGORIES` (walls, floors,
ceilings, ...) become instance 0, the structure, as in the procedural houses; every other
instance is a distractor object keeping its raw category name.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from compassnav.sim.assets.flatten import TEXTURE_SUMMARY_PX
from compassnav.sim.habitat_export.geometry import from_habitat_frame
from compassnav.sim.mesh import Material, SceneMesh

HEADER = "HM3D Semantic Annotations"
MATCH_TOLERANCE_M = 0.05

GOAL_CATEGORY_NAMES: dict[str, str] = {
    "chair": "chair", "armchair": "chair", "office chair": "chair", "dining chair": "chair", "stool": "chair",
    "bed": "bed", "double bed": "bed", "single bed": "bed", "bunk bed": "bed",
    "toilet": "toilet", "toilet seat": "toilet",
    "sofa": "sofa", "couch": "sofa", "sofa chair": "sofa", "sectional sofa": "sofa",
    "plant": "potted_plant", "potted plant": "potted_plant", "potted_plant": "potted_plant",
    "flower pot": "potted_plant", "house plant": "potted_plant",
    "tv": "tv_monitor", "tv_monitor": "tv_monitor", "tv monitor": "tv_monitor", "television": "tv_monitor",
    "monitor": "tv_monitor", "computer monitor": "tv_monitor", "tv screen": "tv_monitor",
}
"""Raw category -> goal category (HM3D's names and habitat's six ObjectNav names; compassnav's
own, as the exporter writes them). ``stool`` counts as a chair, as HM3D's ObjectNav mapping does."""

STRUCTURE_CATEGORIES: frozenset[str] = frozenset({
    "wall", "floor", "ceiling", "unknown", "", "stairs", "stair", "door frame", "window frame", "beam",
    "column", "pillar", "railing", "baseboard", "wall /otherroom", "floor /otherroom", "ceiling /otherroom",
})
"""Raw categories that are the building, not objects: instance 0 (structure) on the mesh."""


class GlbSceneError(ValueError):
    """A scene's files cannot be read: names the file (and the line, for the txt)."""

    def __init__(self, file: str | Path, line: int | None, message: str) -> None:
        self.file, self.line, self.message = str(file), line, message
        where = f"{file}:{line}" if line is not None else str(file)
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class SemanticEntry:
    id: int
    color: tuple[int, int, int]
    category: str  # raw, as in the txt
    region: int


@dataclass(frozen=True)
class SceneFiles:
    folder: Path
    stem: str
    glb: Path
    semantic_glb: Path
    semantic_txt: Path


def scene_files(folder: str | Path) -> SceneFiles:
    """The three files of a scene folder; GlbSceneError naming what is missing."""
    folder = Path(folder)
    if not folder.is_dir():
        raise GlbSceneError(folder, None, "not a folder")
    visual = sorted(p for p in folder.glob("*.glb") if not p.name.endswith((".semantic.glb", ".basis.glb")))
    if not visual:
        basis = sorted(folder.glob("*.basis.glb"))
        hint = f" (only {basis[0].name}: basis-compressed textures are not supported, use HM3D's plain .glb)" if basis else ""
        raise GlbSceneError(folder, None, f"no visual mesh <id>.glb{hint}")
    stems = [p.name[: -len(".glb")] for p in visual]
    stem = next((s for s in stems if folder.name.endswith(s)), stems[0])
    files = SceneFiles(folder, stem, folder / f"{stem}.glb", folder / f"{stem}.semantic.glb", folder / f"{stem}.semantic.txt")
    for path in (files.semantic_glb, files.semantic_txt):
        if not path.is_file():
            raise GlbSceneError(path, None, "missing (a scene needs <id>.glb, <id>.semantic.glb and <id>.semantic.txt)")
    return files


_LINE = re.compile(r'^\s*(\d+)\s*,\s*([0-9A-Fa-f]{6})\s*,\s*"(.*)"\s*,\s*(-?\d+)\s*$')


def read_semantic_txt(path: str | Path) -> list[SemanticEntry]:
    """The txt's instances; GlbSceneError(path, line) on a header, line, id or colour it cannot take."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise GlbSceneError(path, None, f"cannot read ({exc})") from exc
    if not lines or HEADER not in lines[0]:
        raise GlbSceneError(path, 1, f"first line must be {HEADER!r}, got {lines[0][:60] if lines else ''!r}")
    out: list[SemanticEntry] = []
    ids: dict[int, int] = {}
    colors: dict[tuple[int, int, int], int] = {}
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None:
            raise GlbSceneError(path, n, f'expected id,RRGGBB,"category",region, got {line[:80]!r}')
        ident, v = int(m.group(1)), int(m.group(2), 16)
        rgb = ((v >> 16) & 0xFF, (v >> 8) & 0xFF, v & 0xFF)
        if ident in ids:
            raise GlbSceneError(path, n, f"instance id {ident} already on line {ids[ident]}")
        if rgb in colors:
            raise GlbSceneError(path, n, f"colour {m.group(2)} already on line {colors[rgb]}")
        ids[ident], colors[rgb] = n, n
        out.append(SemanticEntry(ident, rgb, m.group(3), int(m.group(4))))
    return out


def goal_category(raw: str) -> str | None:
    """The goal category a raw name stands for (None: not a goal)."""
    return GOAL_CATEGORY_NAMES.get(raw.strip().lower())


def is_structure(raw: str) -> bool:
    return raw.strip().lower() in STRUCTURE_CATEGORIES


@dataclass
class _Part:
    positions: np.ndarray  # (V, 3) float64, ours
    normals: np.ndarray | None
    colors: np.ndarray  # (V, 3) uint8
    faces: np.ndarray  # (F, 3) int64
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None


def _load_scene(path: Path) -> trimesh.Scene:
    try:
        return trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh raises many kinds on a broken file
        raise GlbSceneError(path, None, f"cannot read the GLB ({type(exc).__name__}: {exc})") from exc


def _parts(path: Path, want_normals: bool) -> list[_Part]:
    """Every primitive of the GLB with its node transform applied, in our frame."""
    scene = _load_scene(path)
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        if not isinstance(geom, trimesh.Trimesh) or not len(geom.faces):
            continue
        v = trimesh.transform_points(np.asarray(geom.vertices, np.float64), transform)
        normals = None
        if want_normals:
            rot = np.asarray(transform, np.float64)[:3, :3]
            n = np.asarray(geom.vertex_normals, np.float64) @ rot.T
            normals = from_habitat_frame(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12))
        colors, uv, texture = _visual(geom)
        parts.append(_Part(from_habitat_frame(v), normals, colors, np.asarray(geom.faces, np.int64), uv, texture))
    return parts


def _visual(geom: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(vertex colours (V, 3) uint8, uv or None, texture (H, W, 3) uint8 or None)."""
    n = len(geom.vertices)
    visual = geom.visual
    attrs = getattr(visual, "vertex_attributes", {}) or {}
    if "color" in attrs and len(attrs["color"]) == n:
        return np.asarray(attrs["color"], np.uint8)[:, :3], None, None
    if isinstance(visual, trimesh.visual.ColorVisuals) and visual.kind == "vertex":
        return np.asarray(visual.vertex_colors, np.uint8)[:, :3], None, None
    material = getattr(visual, "material", None)
    base = np.array([200, 200, 200], np.uint8)
    if material is not None:
        factor = getattr(material, "baseColorFactor", None)
        if factor is not None:
            base = np.asarray(factor, np.float64)[:3]
            base = (base * 255 if base.max() <= 1.0 else base).clip(0, 255).astype(np.uint8)
        image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        uv = getattr(visual, "uv", None)
        if image is not None and uv is not None and len(uv) == n:
            texture = np.asarray(image.convert("RGB"), np.uint8)
            return _texture_colors(texture, np.asarray(uv, np.float64)), np.asarray(uv, np.float32), texture
    return np.tile(base, (n, 1)), None, None


def _texture_colors(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The box-filtered texture's colour at each uv (as flatten.vertex_colors)."""
    from PIL import Image

    img = Image.fromarray(texture)
    side = min(TEXTURE_SUMMARY_PX, img.width, img.height)
    small = np.asarray(img.resize((side, side), Image.Resampling.BOX), dtype=np.uint8)
    h, w = small.shape[:2]
    cols = np.minimum((np.mod(uv[:, 0], 1.0) * w).astype(np.int64), w - 1)
    rows = np.minimum(((1.0 - np.mod(uv[:, 1], 1.0)) * h).astype(np.int64), h - 1)
    return small[rows, cols]


@dataclass
class GlbScene:
    """A scene folder read: the visual mesh (ours, z up, instance per vertex: txt id, 0 for
    structure and unknown), the txt's entries, and what reading it found."""

    files: SceneFiles
    mesh: SceneMesh
    face_instance: np.ndarray  # (F,) txt instance id of each mesh triangle (0: unknown)
    entries: dict[int, SemanticEntry]
    far_matches: float = 0.0  # share of visual triangles whose semantic match lies > MATCH_TOLERANCE_M away
    notes: list[str] = field(default_factory=list)


def _texel_colors(part: _Part) -> np.ndarray:
    """(F, 3) uint8: the texel under each triangle's uv centroid, nearest, unfiltered."""
    tex, uv = part.texture, np.asarray(part.uv, np.float64)
    h, w = tex.shape[:2]
    c = uv[part.faces].mean(axis=1)
    cols = np.minimum((np.mod(c[:, 0], 1.0) * w).astype(np.int64), w - 1)
    rows = np.minimum(((1.0 - np.mod(c[:, 1], 1.0)) * h).astype(np.int64), h - 1)  # uv origin bottom-left
    return tex[rows, cols, :3]


def _semantic_faces(files: SceneFiles, entries: list[SemanticEntry]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(face centroids (F, 3) ours, face instance id (F,), notes) of the semantic mesh."""
    by_color = {e.color: e.id for e in entries}
    cents, ids = [], []
    padding = total = 0
    for part in _parts(files.semantic_glb, want_normals=False):
        textured = part.texture is not None and part.uv is not None
        fc = (_texel_colors(part) if textured else part.colors[part.faces[:, 0]]).astype(np.int64)
        key = (fc[:, 0] << 16) | (fc[:, 1] << 8) | fc[:, 2]
        uniq, inverse = np.unique(key, return_inverse=True)
        lut = np.zeros(len(uniq), np.int64)
        unknown = []
        for k, value in enumerate(uniq.tolist()):
            rgb = ((value >> 16) & 0xFF, (value >> 8) & 0xFF, value & 0xFF)
            if rgb in by_color:
                lut[k] = by_color[rgb]
            elif value != 0:
                unknown.append(k)
        if unknown and not textured:
            names = ", ".join(f"{uniq[k]:06X}" for k in unknown[:8])
            raise GlbSceneError(files.semantic_glb, None, f"{len(unknown)} vertex colour(s) not listed in "
                                f"{files.semantic_txt.name}: {names}")
        padding += int(np.isin(inverse, unknown).sum())
        total += len(inverse)
        ids.append(lut[inverse])
        cents.append(part.positions[part.faces].mean(axis=1))
    if not cents:
        raise GlbSceneError(files.semantic_glb, None, "no triangles")
    notes = [f"{padding / total:.2%} of the semantic triangles sample a texel {files.semantic_txt.name} does not list "
             "(atlas padding): structure"] if padding else []
    return np.concatenate(cents), np.concatenate(ids), notes


def read_scene(folder: str | Path) -> GlbScene:
    """Read a scene folder (module doc); GlbSceneError naming the file on anything unreadable."""
    files = scene_files(folder)
    entries = read_semantic_txt(files.semantic_txt)
    sem_cent, sem_ids, sem_notes = _semantic_faces(files, entries)
    parts = _parts(files.glb, want_normals=True)
    if not parts:
        raise GlbSceneError(files.glb, None, "no triangles")
    # one vertex list over every primitive; textures numbered in primitive order
    textures: list[np.ndarray] = []
    pos, nor, col, uv, layer, faces = [], [], [], [], [], []
    offset = 0
    for p in parts:
        pos.append(p.positions)
        nor.append(p.normals)
        col.append(p.colors)
        uv.append(p.uv if p.uv is not None else np.zeros((len(p.positions), 2), np.float32))
        if p.texture is not None:
            layer.append(np.full(len(p.positions), len(textures), np.int32))
            textures.append(np.ascontiguousarray(p.texture))
        else:
            layer.append(np.full(len(p.positions), -1, np.int32))
        faces.append(p.faces + offset)
        offset += len(p.positions)
    positions, normals = np.concatenate(pos), np.concatenate(nor)
    face_v = np.concatenate(faces)
    centroids = positions[face_v].mean(axis=1)
    dist, nearest = cKDTree(sem_cent).query(centroids, k=1, workers=-1)
    face_inst = sem_ids[nearest]
    entry_map = {e.id: e for e in entries}
    structure = {i for i, e in entry_map.items() if is_structure(e.category)} | {0}
    obj_inst = np.where(np.isin(face_inst, list(structure)), 0, face_inst)
    # a vertex shared by faces of two instances is split, so the instance is constant per face
    pairs = np.stack([face_v.ravel(), np.repeat(obj_inst, 3)], axis=1)
    uniq, inverse = np.unique(pairs, axis=0, return_inverse=True)
    v = uniq[:, 0]
    uv_all, layer_all = np.concatenate(uv), np.concatenate(layer)
    mesh = SceneMesh(
        positions[v].astype(np.float32), normals[v].astype(np.float32), np.concatenate(col)[v].astype(np.uint8),
        uniq[:, 1].astype(np.int32), np.full(len(v), Material.TEXTURED, np.uint8),
        inverse.reshape(-1, 3).astype(np.uint32),
        uv_all[v].astype(np.float32) if textures else None, layer_all[v].astype(np.int32) if textures else None,
        tuple(textures),
    )
    far = float(np.mean(dist > MATCH_TOLERANCE_M)) if len(dist) else 0.0
    notes = [f"{far:.2%} of the visual triangles lie > {MATCH_TOLERANCE_M} m from any semantic triangle"] if far else []
    return GlbScene(files, mesh, face_inst, entry_map, far, sem_notes + notes)
