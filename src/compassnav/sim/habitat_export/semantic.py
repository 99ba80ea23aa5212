"""A house's instances as HM3D v0.2 semantic annotations (``<scene>.semantic.txt``).

The txt is what habitat-sim's ``SemanticScene::loadHM3DHouse`` reads: a first line
``HM3D Semantic Annotations``, then one line per instance
``<id>,<RRGGBB>,"<category>",<region id>`` (hex colour without ``#``, category quoted,
region -1 where none). habitat-sim maps a semantic-mesh vertex colour to the instance
with that colour, so every instance needs a colour of its own and colour 000000 stays
habitat's "Unknown" (id 0).

Ids. A furniture piece keeps its :class:`~compassnav.sim.types.SceneObject` id (so an
episode goal's ``object_id`` is the instance habitat renders); the structure, instance 0
in compassnav's mesh, is split the way HM3D annotates it: a ``floor`` and a ``ceiling``
per room (region = the room's index) and one ``wall`` (region -1, walls are shared by
two rooms), with ids after the last object's. Regions are room indices in the house.
Goal categories take habitat's names (``plant``); the others keep compassnav's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compassnav.sim.episode_files import to_habitat_category
from compassnav.sim.mesh import SceneMesh

HEADER = "HM3D Semantic Annotations"
_COLOR_MULTIPLIER = 0x9E3779  # odd: i -> i * m mod 2**24 is a bijection, so colours never collide
MAX_INSTANCES = 2**24 - 1


@dataclass(frozen=True)
class SemanticInstance:
    id: int
    category: str
    region: int

    @property
    def color(self) -> tuple[int, int, int]:
        return instance_color(self.id)

    @property
    def hex(self) -> str:
        return "{:02X}{:02X}{:02X}".format(*self.color)


def instance_color(instance_id: int) -> tuple[int, int, int]:
    """The unique 24-bit colour of instance ``instance_id`` (0 -> black, habitat's Unknown)."""
    if not 0 <= int(instance_id) <= MAX_INSTANCES:
        raise ValueError(f"instance id {instance_id} out of range 0..{MAX_INSTANCES}")
    v = (int(instance_id) * _COLOR_MULTIPLIER) % (1 << 24)
    return (v >> 16) & 0xFF, (v >> 8) & 0xFF, v & 0xFF


def _face_normals(mesh: SceneMesh) -> np.ndarray:
    p = mesh.positions[mesh.faces].astype(np.float64)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _room_index(house, points: np.ndarray) -> np.ndarray:
    out = np.full(len(points), -1, np.int64)
    for r, room in enumerate(house.rooms):
        inside = (points[:, 0] >= room.x0) & (points[:, 0] <= room.x1) & (points[:, 1] >= room.y0) & (points[:, 1] <= room.y1)
        out[(out < 0) & inside] = r
    return out


def annotate(house) -> tuple[np.ndarray, list[SemanticInstance]]:
    """(face instance id (F,), the instances that own at least one face, by id)."""
    mesh = house.mesh
    face_inst = np.asarray(mesh.instance, dtype=np.int64)[mesh.faces[:, 0]].copy()
    instances: dict[int, SemanticInstance] = {}
    for k, obj in enumerate(house.objects):
        region = int(house.placed[k].room) if k < len(house.placed) else -1
        instances[int(obj.id)] = SemanticInstance(int(obj.id), to_habitat_category(obj.category), region)
    structure = np.nonzero(face_inst == 0)[0]
    next_id = max(instances, default=0) + 1
    if len(structure):
        normals = _face_normals(mesh)[structure]
        centres = mesh.positions[mesh.faces[structure]].astype(np.float64).mean(axis=1)
        rooms = _room_index(house, centres[:, :2])
        height = float(house.config.wall_height)
        floor = (normals[:, 2] > 0.99) & (np.abs(centres[:, 2]) < 1e-3)
        ceiling = (normals[:, 2] < -0.99) & (np.abs(centres[:, 2] - height) < 1e-3)
        for kind, mask in (("floor", floor), ("ceiling", ceiling)):
            for r in range(len(house.rooms)):
                sel = mask & (rooms == r)
                if sel.any():
                    instances[next_id] = SemanticInstance(next_id, kind, r)
                    face_inst[structure[sel]] = next_id
                    next_id += 1
        wall = face_inst[structure] == 0
        if wall.any():
            instances[next_id] = SemanticInstance(next_id, "wall", -1)
            face_inst[structure[wall]] = next_id
    if next_id > MAX_INSTANCES:
        raise ValueError(f"{next_id} semantic instances exceed the 24-bit colours")
    present = set(np.unique(face_inst).tolist())
    return face_inst, [instances[i] for i in sorted(instances) if i in present]


def split_by_instance(mesh: SceneMesh, face_inst: np.ndarray) -> tuple[SceneMesh, np.ndarray]:
    """``mesh`` with a vertex duplicated wherever faces of two instances share it, and the
    (V',) instance of each new vertex: every vertex then belongs to exactly one instance."""
    pairs = np.stack([mesh.faces.ravel().astype(np.int64), np.repeat(face_inst, 3)], axis=1)
    uniq, inverse = np.unique(pairs, axis=0, return_inverse=True)
    v = uniq[:, 0]
    out = SceneMesh(
        mesh.positions[v], mesh.normals[v], mesh.colors[v], uniq[:, 1].astype(np.int32), mesh.material[v],
        inverse.reshape(-1, 3).astype(np.uint32),
    )
    return out, uniq[:, 1]


def semantic_txt(instances: list[SemanticInstance]) -> str:
    """The txt's text: header, then ``id,RRGGBB,"category",region`` per instance."""
    lines = [HEADER]
    for inst in instances:
        if '"' in inst.category:
            raise ValueError(f"category {inst.category!r}: a double quote would break the txt")
        lines.append(f'{inst.id},{inst.hex},"{inst.category}",{inst.region}')
    return "\n".join(lines) + "\n"


def read_semantic_txt(text: str) -> list[SemanticInstance]:
    """The instances of a txt (ours or HM3D's), split as habitat-sim splits a line: on the
    quotes, since a category may hold commas."""
    lines = text.splitlines()
    if not lines or HEADER not in lines[0]:
        raise ValueError(f"not an HM3D semantic txt: first line {lines[0] if lines else ''!r}")
    out = []
    for line in lines[1:]:
        if not line.strip():
            continue
        parts = line.split('"')
        ident = parts[0].split(",")[0].strip()
        out.append(SemanticInstance(int(ident), parts[1], int(parts[-1].strip(" ,"))))
    return out


def read_semantic_colors(text: str) -> dict[int, tuple[int, int, int]]:
    """{instance id: (r, g, b)} as a txt states them."""
    colors = {}
    for line in text.splitlines()[1:]:
        if line.strip():
            ident, color = (t.strip() for t in line.split('"')[0].split(",")[:2])
            v = int(color, 16)
            colors[int(ident)] = ((v >> 16) & 0xFF, (v >> 8) & 0xFF, v & 0xFF)
    return colors
