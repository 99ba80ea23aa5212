"""Procedural houses out as a habitat-sim scene dataset (HM3D v0.2 layout) with ObjectNav episodes.

``export_scenes(out, split, n, ...)`` writes::

    OUT/
      <name>.scene_dataset_config.json          habitat-sim's scene dataset config
      <split>/<NNNNN>-<stem>/<stem>.glb          visual mesh, y up, vertex colours + PNG textures
      <split>/<NNNNN>-<stem>/<stem>.semantic.glb flat per-vertex instance colours
      <split>/<NNNNN>-<stem>/<stem>.semantic.txt HM3D Semantic Annotations
      episodes/objectnav/<split>/<split>.json.gz habitat-lab ObjectNav-v1 (category maps)
      episodes/objectnav/<split>/content/<stem>.json.gz   the scene's episodes and goals
      export.json                                what was exported from what (compassnav)
      CREDITS.txt                                the catalog models shown (catalog furniture)

with ``<stem> = procedural-<split>-<NNNNN>`` for scene ``procedural/<split>/<NNNNN>``: the
per-scene folder is HM3D's ``<index>-<id>``, file names carry no dots but their suffixes,
as habitat-sim's ``%%CONFIG_NAME_AS_ASSET_FILENAME%%`` (the stage file's name without its
extension) needs. For habitat, place ``OUT`` as ``data/scene_datasets/<name>`` (``name``
defaults to OUT's folder name): the episodes' ``scene_id`` is ``<name>/<split>/...glb``
under habitat's ``scenes_dir`` and their ``scene_dataset_config``
``./data/scene_datasets/<name>/<name>.scene_dataset_config.json``; ``episodes/objectnav``
goes wherever habitat-lab's ``dataset.data_path`` points (``.../{split}/{split}.json.gz``).

No navmesh is written (habitat-sim builds one from the stage when asked to recompute).
The export goes to a sibling folder first and is renamed into place when complete.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from compassnav.sim.assets.attribution import attribution_lines
from compassnav.sim.assets.source import asset_source_record, furniture_library
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.habitat_export.episodes import (
    content_document,
    content_name,
    split_document,
    write_json_gz,
)
from compassnav.sim.habitat_export.geometry import semantic_scene, visual_scene, write_glb
from compassnav.sim.habitat_export.semantic import annotate, semantic_txt, split_by_instance
from compassnav.sim.procedural.scenes import check_split, scene_id, split_size
from compassnav.sim.procedural.simulator import build_house

MANIFEST = "export.json"
FORMAT = "compassnav-habitat-scene-dataset"
FORMAT_VERSION = 1
EPISODES_DIR = "episodes/objectnav"
SEMANTIC_DEFAULTS = {
    "up": [0, 1, 0],
    "front": [0, 0, -1],
    "origin": [0, 0, 0],
    "units_to_meters": 1.0,
    "semantic_asset": "%%CONFIG_NAME_AS_ASSET_FILENAME%%.semantic.glb",
    "semantic_descriptor_filename": "%%CONFIG_NAME_AS_ASSET_FILENAME%%.semantic.txt",
    "has_semantic_textures": False,
    "semantic_up": [0, 1, 0],
    "semantic_front": [0, 0, -1],
}
"""The stages' ``default_attributes``: HM3D v0.2's annotated config's semantic keys, with
vertex-coloured (not textured) semantic meshes; both meshes are in the stage's y-up frame."""


def scene_stem(split: str, index: int) -> str:
    """The files' base name of scene ``index`` of ``split``: ``procedural-val-00003``."""
    return f"procedural-{split}-{int(index):05d}"


def scene_folder(split: str, index: int) -> str:
    """HM3D's per-scene folder name ``<index>-<id>``: ``00003-procedural-val-00003``."""
    return f"{int(index):05d}-{scene_stem(split, index)}"


def dataset_config(stage_paths: list[str]) -> dict:
    """habitat-sim's scene dataset config over the exported stages (paths relative to it).
    Each stage is listed by name: a ``*.glb`` glob would also take the semantic meshes."""
    return {
        "stages": {"default_attributes": dict(SEMANTIC_DEFAULTS), "paths": {".glb": list(stage_paths)}},
        "objects": {},
        "light_setups": {},
        "scene_instances": {},
        "semantic_scene_descriptor_instances": {},
    }


@dataclass
class ExportedScene:
    scene_id: str  # compassnav's
    habitat_scene_id: str  # under habitat's scenes_dir
    folder: str
    triangles: int
    instances: int
    episodes: int
    textures: int
    bytes: dict[str, int]
    seconds: float
    models: list[str] = field(default_factory=list)


@dataclass
class ExportReport:
    out: Path
    name: str
    split: str
    scenes: list[ExportedScene]
    seconds: float

    @property
    def total_bytes(self) -> int:
        return sum(sum(s.bytes.values()) for s in self.scenes)


def check_out(out: Path, overwrite: bool) -> None:
    """``out`` must be absent or empty, or (``overwrite``) a previous export: never a folder
    of something else, which replacing it would delete."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ValueError(f"--out {str(out)!r} exists and is not empty; pass --overwrite to replace it")
        if not (out / MANIFEST).is_file():
            raise ValueError(f"--out {str(out)!r} is not a previous export (no {MANIFEST}); "
                             "--overwrite replaces exports only: remove it or pick another folder")


def export_scenes(
    out: str | Path, split: str, num_scenes: int, config: SimConfig | None = None, *,
    episodes_per_scene: int = 10, seed: int = 0, scene_offset: int = 0, overwrite: bool = False,
    name: str | None = None, progress: Callable[[ExportedScene], None] | None = None,
) -> ExportReport:
    """Export scenes ``scene_offset .. scene_offset + num_scenes - 1`` of ``split`` (module doc)."""
    check_split(split)
    if num_scenes < 1:
        raise ValueError(f"number of scenes must be positive, got {num_scenes}")
    if episodes_per_scene < 0:
        raise ValueError(f"episodes per scene must be >= 0, got {episodes_per_scene}")
    if scene_offset < 0 or scene_offset + num_scenes > split_size(split):
        raise ValueError(f"scenes {scene_offset}..{scene_offset + num_scenes - 1} are not all in split {split!r} "
                         f"(0..{split_size(split) - 1})")
    config = config or SimConfig()
    out = Path(out)
    check_out(out, overwrite)
    name = name or out.resolve().name
    if not name or "/" in name or name in (".", ".."):
        raise ValueError(f"dataset name {name!r} must be a plain folder name")
    out.resolve().parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.resolve().name}.partial-", dir=out.resolve().parent))
    try:
        report = _export_into(work, out, split, num_scenes, config, episodes_per_scene, seed, scene_offset, name,
                              progress)
        if out.exists():
            shutil.rmtree(out)
        work.rename(out)
        return report
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)


def _export_into(work: Path, out: Path, split: str, num_scenes: int, config: SimConfig, per_scene: int, seed: int,
                 scene_offset: int, name: str, progress) -> ExportReport:
    t_all = time.perf_counter()
    config_name = f"{name}.scene_dataset_config.json"
    habitat_config_path = f"./data/scene_datasets/{name}/{config_name}"
    episodes_root = work / EPISODES_DIR / split
    scenes: list[ExportedScene] = []
    stage_paths: list[str] = []
    models: set[str] = set()
    for index in range(scene_offset, scene_offset + num_scenes):
        t0 = time.perf_counter()
        sid = scene_id(split, index)
        house = build_house(sid, config)
        stem, folder = scene_stem(split, index), scene_folder(split, index)
        rel = f"{split}/{folder}/{stem}.glb"
        habitat_sid = f"{name}/{rel}"
        target = work / split / folder
        target.mkdir(parents=True)
        sizes = {"glb": write_glb(visual_scene(house.mesh), target / f"{stem}.glb")}
        face_inst, instances = annotate(house)
        sem_mesh, vertex_inst = split_by_instance(house.mesh, face_inst)
        colors = {inst.id: inst.color for inst in instances}
        sizes["semantic_glb"] = write_glb(semantic_scene(sem_mesh, vertex_inst, colors), target / f"{stem}.semantic.glb",
                                           normals=False)
        txt = semantic_txt(instances)
        (target / f"{stem}.semantic.txt").write_text(txt, encoding="utf-8")
        sizes["semantic_txt"] = len(txt.encode())
        episodes = []
        if per_scene:
            episodes = sample_objectnav_episodes(sid, house.navgrid, house.objects, per_scene, seed, config.episodes,
                                                 success_distance=config.success_distance)
        regions = {int(o.id): int(house.placed[k].room) for k, o in enumerate(house.objects)}
        doc = content_document(episodes, house.objects, regions, habitat_sid, habitat_config_path, house.navgrid, sid)
        sizes["episodes"] = write_json_gz(episodes_root / "content" / f"{content_name(habitat_sid)}.json.gz", doc)
        stage_paths.append(rel)
        models.update(house.models)
        scene = ExportedScene(sid, habitat_sid, f"{split}/{folder}", house.mesh.num_triangles, len(instances),
                              len(episodes), len(house.mesh.textures), sizes, time.perf_counter() - t0,
                              list(house.models))
        scenes.append(scene)
        if progress is not None:
            progress(scene)
    write_json_gz(episodes_root / f"{split}.json.gz", split_document())
    (work / config_name).write_text(json.dumps(dataset_config(stage_paths), indent=2) + "\n", encoding="utf-8")
    credits = _credits(config, models)
    if credits:
        (work / "CREDITS.txt").write_text("\n".join(credits) + "\n", encoding="utf-8")
    report = ExportReport(out, name, split, scenes, time.perf_counter() - t_all)
    manifest = {
        "format": FORMAT, "version": FORMAT_VERSION, "name": name, "split": split,
        "scene_dataset_config": config_name, "episodes": f"{EPISODES_DIR}/{split}/{split}.json.gz",
        "frame": "y up, front -z: habitat = [x, z, -y] of compassnav's [x, y, z]",
        "episode_seed": seed, "episodes_per_scene": per_scene, "scene_offset": scene_offset,
        "asset_source": asset_source_record(config.house.furniture, config.house.model_triangles),
        "sim_config": config.model_dump(mode="json"),
        "scenes": [asdict(s) for s in scenes],
    }
    (work / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return report


def _credits(config: SimConfig, models: set[str]) -> list[str]:
    library = furniture_library(config.house.furniture, None)  # credits need the entries, not the meshes
    if library is None or not models:
        return []
    return attribution_lines(library.catalog, [library.model(m) for m in sorted(models)])
